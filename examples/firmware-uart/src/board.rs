//! QEMU's `mps2-an386` (ARM's MPS2 with the AN386 Cortex-M4 image), from QEMU's
//! `hw/arm/mps2.c` and ARM's AN386 application note: the peripherals this firmware uses, their
//! interrupts, and the one interrupt handler that dispatches them.

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{NVIC, SCB, SYST};
use cortex_m_rt::exception;

use crate::uart::{self, Uart, UartState};

/// SYSCLK: the APB peripherals' clock and the core's, Hz.
pub const SYSCLK_HZ: u32 = 25_000_000;
/// UART0 (the first `-serial`): the total station.
const UART0: usize = 0x4000_4000;
/// UART1 (the second `-serial`): the robot's helper on the host.
const UART1: usize = 0x4000_5000;
/// CMSDK APB timer 0: embassy's timekeeper.
const TIMER0: usize = 0x4000_0000;
/// CMSDK APB timer 1: embassy's alarm.
const TIMER1: usize = 0x4000_1000;

/// External interrupt numbers (NVIC).
const UART0_RX: u16 = 0;
const UART0_TX: u16 = 1;
const UART1_RX: u16 = 2;
const UART1_TX: u16 = 3;
const TIMER0_IRQ: u16 = 8;
const TIMER1_IRQ: u16 = 9;
/// The TX and RX overruns of UARTs 0–2, combined.
const UART_OVERFLOW: u16 = 12;

/// An external interrupt's number.
#[derive(Clone, Copy)]
pub struct Irq(pub u16);

// SAFETY: the numbers are the board's external interrupts (below its 32).
unsafe impl cortex_m::interrupt::InterruptNumber for Irq {
    fn number(self) -> u16 {
        self.0
    }
}

static STATION_STATE: UartState = UartState::new();
static ROBOT_STATE: UartState = UartState::new();

/// The two UARTs, and the cycle clock.
pub struct Board {
    /// UART0, wired to the total station.
    pub station: Uart,
    /// UART1, wired to the robot's helper.
    pub robot: Uart,
}

/// Sets up the time driver (timers 0 and 1), SysTick as the cycle clock, and both UARTs at
/// `baud`, then unmasks their interrupts.
pub fn init(baud: u32) -> Board {
    let peripherals = cortex_m::Peripherals::take();
    let Some(mut peripherals) = peripherals else {
        crate::fail("the core peripherals were taken twice");
    };
    start_cycle_clock(&mut peripherals.SYST);
    // SAFETY: TIMER0 and TIMER1 are CMSDK APB timers (the board's memory map), handed to the
    // time driver alone.
    let (timekeeper, alarm) = unsafe {
        (
            embassy_time::driver_cmsdk::regs::Registers::new_mmio_at(TIMER0),
            embassy_time::driver_cmsdk::regs::Registers::new_mmio_at(TIMER1),
        )
    };
    embassy_time::driver_cmsdk::init_cortex_m(
        SYSCLK_HZ,
        Irq(TIMER0_IRQ),
        timekeeper,
        Irq(TIMER1_IRQ),
        alarm,
    );
    let board = Board {
        station: Uart::new(UART0, &STATION_STATE, SYSCLK_HZ, baud),
        robot: Uart::new(UART1, &ROBOT_STATE, SYSCLK_HZ, baud),
    };
    for irq in [UART0_RX, UART0_TX, UART1_RX, UART1_TX, UART_OVERFLOW] {
        // SAFETY: their handler is `DefaultHandler` below; nothing relies on them masked.
        unsafe { NVIC::unmask(Irq(irq)) };
    }
    board
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    match irqn {
        n if n == UART0_RX as i16 || n == UART0_TX as i16 => {
            uart::on_interrupt(UART0, &STATION_STATE);
        }
        n if n == UART1_RX as i16 || n == UART1_TX as i16 => {
            uart::on_interrupt(UART1, &ROBOT_STATE);
        }
        n if n == UART_OVERFLOW as i16 => {
            uart::on_interrupt(UART0, &STATION_STATE);
            uart::on_interrupt(UART1, &ROBOT_STATE);
        }
        // SAFETY: called from the timers' own interrupts, once each.
        n if n == TIMER0_IRQ as i16 => unsafe {
            embassy_time::driver_cmsdk::on_interrupt_timekeeping()
        },
        n if n == TIMER1_IRQ as i16 => unsafe { embassy_time::driver_cmsdk::on_interrupt_alarm() },
        _ => crate::fail("an unexpected interrupt"),
    }
}

#[exception]
unsafe fn HardFault(_frame: &cortex_m_rt::ExceptionFrame) -> ! {
    crate::fail("a hard fault")
}

/// SysTick wraps counted (every 2²⁴ core cycles).
static SYSTICK_WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    SYSTICK_WRAPS.fetch_add(1, Ordering::Relaxed);
}

fn start_cycle_clock(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

/// Core clock cycles (25 MHz) since boot: SysTick extended by its wraps. Under QEMU's
/// `-icount shift=0` one nanosecond of virtual time passes per instruction, so while the core
/// runs one cycle is 40 instructions.
pub fn cycles() -> u64 {
    critical_section::with(|_| {
        let current = SYST::get_current();
        let mut wraps = SYSTICK_WRAPS.load(Ordering::Relaxed);
        // A wrap not yet counted: SysTick is pending and the counter has just been reloaded.
        if SCB::is_pendst_pending() && current > 0x0080_0000 {
            wraps += 1;
        }
        u64::from(wraps) << 24 | u64::from(0x00FF_FFFF - current)
    })
}

/// Instructions per core cycle under `-icount shift=0` (1 GHz of instructions, a 25 MHz core).
pub const INSTRUCTIONS_PER_CYCLE: u64 = 1_000_000_000 / SYSCLK_HZ as u64;
