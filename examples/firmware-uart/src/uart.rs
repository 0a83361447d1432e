//! An interrupt-driven `embedded-io-async` driver for the ARM CMSDK APB UART (the UARTs of the
//! MPS2 boards and of QEMU's `mps2-an386`).
//!
//! Written from QEMU's model (`hw/char/cmsdk-apb-uart.c`, which follows ARM's Cortex-M System
//! Design Kit Technical Reference Manual, DDI 0479C) and ARM's register block for the same UART
//! in its Corstone-300 peripheral access crate (`corstone300-pac`, `uart0`):
//!
//! | offset | register | bits used here |
//! |---|---|---|
//! | 0x000 | DATA | read: the received byte (clears RX full); write: the byte to send |
//! | 0x004 | STATE | 0 TX buffer full, 1 RX buffer full, 2 TX overrun, 3 RX overrun (W1C) |
//! | 0x008 | CTRL | 0 TX enable, 1 RX enable, 2 TX interrupt, 3 RX interrupt, 5 RX overrun interrupt |
//! | 0x00C | INTSTATUS / INTCLEAR | 0 TX, 1 RX, 2 TX overrun, 3 RX overrun (write 1 to clear) |
//! | 0x010 | BAUDDIV | PCLK / baud, at least 16 |
//!
//! The UART has one byte of buffer each way. The RX interrupt is raised when a byte arrives
//! and stays raised until cleared; reading DATA does not clear it, so the handler clears it
//! first and then drains DATA while RX-full is set (a byte arriving after the drain raises it
//! anew). Bytes go into a 256-byte ring that the reader empties; while the ring is full the
//! handler leaves the byte in DATA and masks the RX interrupt, and the reader, having made
//! room, unmasks it and drains again — so nothing is dropped while the sender waits (QEMU's
//! model holds bytes back in its chardev while RX-full is set; on the hardware the next byte
//! overruns). The TX interrupt is raised when the TX buffer empties; a writer that finds it full
//! enables that interrupt and waits. A byte the UART lost is an overrun: the next read fails
//! with [`UartError::Overrun`].

use core::cell::RefCell;
use core::future::poll_fn;
use core::task::Poll;

use critical_section::Mutex;
use embassy_sync::waitqueue::AtomicWaker;
use heapless::Deque;

/// DATA.
const DATA: usize = 0x000;
/// STATE.
const STATE: usize = 0x004;
/// CTRL.
const CTRL: usize = 0x008;
/// INTSTATUS (read) / INTCLEAR (write).
const INTSTATUS: usize = 0x00C;
/// BAUDDIV.
const BAUDDIV: usize = 0x010;

const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const STATE_RX_OVERRUN: u32 = 1 << 3;
const CTRL_TX_ENABLE: u32 = 1 << 0;
const CTRL_RX_ENABLE: u32 = 1 << 1;
const CTRL_TX_INTERRUPT: u32 = 1 << 2;
const CTRL_RX_INTERRUPT: u32 = 1 << 3;
const CTRL_RX_OVERRUN_INTERRUPT: u32 = 1 << 5;
const INT_TX: u32 = 1 << 0;
const INT_RX: u32 = 1 << 1;
const INT_RX_OVERRUN: u32 = 1 << 3;

/// Bytes received and not yet read.
const RING: usize = 256;

/// What a UART read can fail with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub enum UartError {
    /// Bytes were lost: the UART overran (a byte came while the last was still unread).
    Overrun,
}

impl core::fmt::Display for UartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("UART overrun: received bytes were lost")
    }
}

impl core::error::Error for UartError {}

impl embedded_io::Error for UartError {
    fn kind(&self) -> embedded_io::ErrorKind {
        embedded_io::ErrorKind::Other
    }
}

/// The receive side: the ring, whether bytes were lost, whether reception waits for room.
struct Rx {
    ring: Deque<u8, RING>,
    overrun: bool,
    paused: bool,
}

/// What the interrupt handler and the driver share: the receive side and the wakers.
pub struct UartState {
    rx: Mutex<RefCell<Rx>>,
    rx_waker: AtomicWaker,
    tx_waker: AtomicWaker,
}

impl UartState {
    /// Empty, for a `static`.
    pub const fn new() -> Self {
        Self {
            rx: Mutex::new(RefCell::new(Rx {
                ring: Deque::new(),
                overrun: false,
                paused: false,
            })),
            rx_waker: AtomicWaker::new(),
            tx_waker: AtomicWaker::new(),
        }
    }
}

/// Moves received bytes from DATA into the ring while it has room; when it is full, leaves the
/// byte in DATA and masks the RX interrupt until a read makes room. Call in a critical section.
fn drain(base: usize, rx: &mut Rx) {
    while read(base, STATE) & STATE_RX_FULL != 0 {
        if rx.ring.is_full() {
            rx.paused = true;
            write(base, CTRL, read(base, CTRL) & !CTRL_RX_INTERRUPT);
            return;
        }
        let _ = rx.ring.push_back(read(base, DATA) as u8);
    }
}

/// One CMSDK APB UART at `base`, with the state its interrupt handler fills.
pub struct Uart {
    base: usize,
    state: &'static UartState,
}

fn read(base: usize, offset: usize) -> u32 {
    // SAFETY: `base` is a CMSDK UART's register block (the board's memory map); these are its
    // 32-bit registers, read with volatile accesses.
    unsafe { core::ptr::read_volatile((base + offset) as *const u32) }
}

fn write(base: usize, offset: usize, value: u32) {
    // SAFETY: as in `read`.
    unsafe { core::ptr::write_volatile((base + offset) as *mut u32, value) }
}

impl Uart {
    /// Sets the UART at `base` to `baud` from `pclk_hz` and enables it with its RX interrupts.
    /// The caller unmasks the RX and TX interrupts in the NVIC and calls [`on_interrupt`] from
    /// both.
    pub fn new(base: usize, state: &'static UartState, pclk_hz: u32, baud: u32) -> Self {
        write(base, CTRL, 0);
        write(base, BAUDDIV, (pclk_hz / baud.max(1)).max(16));
        write(base, INTSTATUS, INT_TX | INT_RX | INT_RX_OVERRUN | 1 << 2);
        write(
            base,
            CTRL,
            CTRL_TX_ENABLE | CTRL_RX_ENABLE | CTRL_RX_INTERRUPT | CTRL_RX_OVERRUN_INTERRUPT,
        );
        Self { base, state }
    }
}

/// The UART's interrupt handler (RX, TX and overrun): received bytes into the ring, the
/// waiting reader or writer woken.
pub fn on_interrupt(base: usize, state: &UartState) {
    let pending = read(base, INTSTATUS);
    if pending & (INT_RX | INT_RX_OVERRUN) != 0 {
        write(base, INTSTATUS, pending & (INT_RX | INT_RX_OVERRUN));
        critical_section::with(|cs| {
            let mut rx = state.rx.borrow(cs).borrow_mut();
            if pending & INT_RX_OVERRUN != 0 || read(base, STATE) & STATE_RX_OVERRUN != 0 {
                write(base, STATE, STATE_RX_OVERRUN);
                rx.overrun = true;
            }
            drain(base, &mut rx);
        });
        state.rx_waker.wake();
    }
    if pending & INT_TX != 0 {
        write(base, INTSTATUS, INT_TX);
        write(base, CTRL, read(base, CTRL) & !CTRL_TX_INTERRUPT);
        state.tx_waker.wake();
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = UartError;
}

impl embedded_io_async::Read for Uart {
    async fn read(&mut self, buf: &mut [u8]) -> Result<usize, UartError> {
        if buf.is_empty() {
            return Ok(0);
        }
        poll_fn(|cx| {
            self.state.rx_waker.register(cx.waker());
            critical_section::with(|cs| {
                let mut rx = self.state.rx.borrow(cs).borrow_mut();
                if rx.overrun {
                    rx.overrun = false;
                    return Poll::Ready(Err(UartError::Overrun));
                }
                let mut n = 0;
                while let Some(slot) = buf.get_mut(n) {
                    let Some(byte) = rx.ring.pop_front() else {
                        break;
                    };
                    *slot = byte;
                    n += 1;
                }
                if n > 0 && rx.paused {
                    // Room again: unmask first, so a byte arriving during the drain interrupts.
                    rx.paused = false;
                    write(self.base, CTRL, read(self.base, CTRL) | CTRL_RX_INTERRUPT);
                    drain(self.base, &mut rx);
                }
                if n == 0 {
                    Poll::Pending
                } else {
                    Poll::Ready(Ok(n))
                }
            })
        })
        .await
    }
}

impl Uart {
    /// Waits until the TX buffer has room (the TX interrupt enabled meanwhile).
    async fn tx_room(&mut self) {
        poll_fn(|cx| {
            self.state.tx_waker.register(cx.waker());
            if read(self.base, STATE) & STATE_TX_FULL == 0 {
                return Poll::Ready(());
            }
            critical_section::with(|_| {
                write(self.base, CTRL, read(self.base, CTRL) | CTRL_TX_INTERRUPT);
            });
            // The buffer may have emptied before the interrupt was enabled.
            if read(self.base, STATE) & STATE_TX_FULL == 0 {
                Poll::Ready(())
            } else {
                Poll::Pending
            }
        })
        .await
    }
}

impl embedded_io_async::Write for Uart {
    async fn write(&mut self, buf: &[u8]) -> Result<usize, UartError> {
        let Some(&first) = buf.first() else {
            return Ok(0);
        };
        self.tx_room().await;
        write(self.base, DATA, u32::from(first));
        let mut n = 1;
        for &byte in buf.get(1..).unwrap_or(&[]) {
            if read(self.base, STATE) & STATE_TX_FULL != 0 {
                break;
            }
            write(self.base, DATA, u32::from(byte));
            n += 1;
        }
        Ok(n)
    }

    async fn flush(&mut self) -> Result<(), UartError> {
        self.tx_room().await;
        Ok(())
    }
}
