//! The URScript the simulated controller understands: a named program with one `movel` or
//! `stopl`, as the tsloc client and common tools send it.

/// What a received program asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// `movel(p[x,y,z,rx,ry,rz], a=A, v=V)`.
    MoveLinear {
        /// Target pose, m and rotation vector.
        pose: [f64; 6],
        /// Acceleration, m/s².
        acceleration: f64,
        /// Speed, m/s.
        speed: f64,
    },
    /// `stopl(a)`: decelerate the tool to rest at `a` m/s².
    Stop {
        /// Deceleration, m/s².
        deceleration: f64,
    },
}

/// A parsed program: its name (`None` for a bare statement) and command.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// The `def` name.
    pub name: Option<String>,
    /// The command.
    pub command: Command,
}

/// Splits complete programs off the front of `buf`: a `def …:` block through its `end` line, or
/// one bare statement line. Returns the programs' text and leaves a partial one in `buf`.
pub fn take_programs(buf: &mut String) -> Vec<String> {
    let mut out = Vec::new();
    loop {
        let trimmed = buf.trim_start();
        let skipped = buf.len() - trimmed.len();
        let end = if trimmed.starts_with("def ") {
            trimmed.match_indices('\n').map(|(i, _)| i + 1).find(|&i| {
                trimmed[..i]
                    .lines()
                    .last()
                    .is_some_and(|l| l.trim() == "end")
            })
        } else {
            trimmed.find('\n').map(|i| i + 1)
        };
        match end {
            Some(e) => {
                out.push(trimmed[..e].to_string());
                buf.drain(..skipped + e);
            }
            None => {
                buf.drain(..skipped);
                return out;
            }
        }
    }
}

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("not a number: {s:?}"))
}

fn keyword(args: &str, key: &str) -> Option<String> {
    args.split(',').find_map(|part| {
        let (k, v) = part.split_once('=')?;
        (k.trim() == key).then(|| v.trim().to_string())
    })
}

/// Parses one program's text (the 1-based line of an error is in the message).
pub fn parse_program(text: &str) -> Result<Program, (i32, String)> {
    let mut name = None;
    let mut command = None;
    for (i, line) in text.lines().enumerate() {
        let line_no = i as i32 + 1;
        let l = line.trim();
        if l.is_empty() || l == "end" || l.starts_with('#') {
            continue;
        }
        if let Some(rest) = l.strip_prefix("def ") {
            let n = rest.trim_end_matches(':').trim_end_matches("()").trim();
            name = Some(n.to_string());
        } else if let Some(args) = l.strip_prefix("movel(").and_then(|a| a.strip_suffix(')')) {
            let open = args
                .find("p[")
                .ok_or((line_no, "movel needs a pose p[…]".into()))?;
            let close = args.find(']').ok_or((line_no, "unclosed pose".into()))?;
            let coords: Vec<f64> = args[open + 2..close]
                .split(',')
                .map(number)
                .collect::<Result<_, _>>()
                .map_err(|e| (line_no, e))?;
            let pose: [f64; 6] = coords
                .try_into()
                .map_err(|_| (line_no, "a pose has six numbers".to_string()))?;
            let rest = &args[close + 1..];
            let get = |k: &str, default: f64| {
                keyword(rest, k)
                    .map_or(Ok(default), |v| number(&v))
                    .map_err(|e| (line_no, e))
            };
            command = Some(Command::MoveLinear {
                pose,
                acceleration: get("a", 1.2)?,
                speed: get("v", 0.25)?,
            });
        } else if let Some(args) = l.strip_prefix("stopl(") {
            let a = args.trim_end().trim_end_matches(')');
            let a = a.strip_prefix("a=").unwrap_or(a);
            let deceleration = number(a).map_err(|e| (line_no, e))?;
            if !(deceleration > 0.0) {
                return Err((
                    line_no,
                    format!("stopl needs a positive deceleration, not {a}"),
                ));
            }
            command = Some(Command::Stop { deceleration });
        } else {
            return Err((line_no, format!("unsupported statement: {l}")));
        }
    }
    let command = command.ok_or((1, "no movel or stopl in the program".to_string()))?;
    Ok(Program { name, command })
}
