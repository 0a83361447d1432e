//! The URScript the simulated controller understands: a `def name():` … `end` program or one
//! bare statement, made of `movel` and `stopl` statements run in order, as the tsloc client
//! and common tools send them. What the model does not have (blend radius, a move time, any
//! other statement) is refused with the line, never ignored.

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

/// A parsed program: its name (`None` for a bare statement) and its statements, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// The `def` name.
    pub name: Option<String>,
    /// The statements (at least one).
    pub commands: Vec<Command>,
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

/// The arguments after a pose, positional in URScript's order `a, v, t, r` or as `key=value`
/// (a positional one after a keyword is refused, as in URScript): `a` and `v` positive, `t` and
/// `r` only as 0 (the model has neither a move time nor blending).
fn move_arguments(args: &str) -> Result<(f64, f64), String> {
    const ORDER: [&str; 4] = ["a", "v", "t", "r"];
    let (mut a, mut v) = (1.2, 0.25);
    let mut keywords = false;
    let parts = args.split(',').map(str::trim).skip_while(|p| p.is_empty());
    for (i, part) in parts.enumerate() {
        let (key, value) = match part.split_once('=') {
            Some((key, value)) => {
                keywords = true;
                (key.trim(), value)
            }
            None if keywords => {
                return Err(format!("a positional argument after a keyword: {part:?}"));
            }
            None => (
                *ORDER
                    .get(i)
                    .ok_or_else(|| format!("movel takes at most 5 arguments, not {part:?}"))?,
                part,
            ),
        };
        let value = number(value)?;
        match key {
            "a" => a = value,
            "v" => v = value,
            "t" | "r" if value == 0.0 => {}
            "t" | "r" => {
                return Err(format!(
                    "{key}={value}: the simulated controller models no move time or blend radius"
                ));
            }
            other => return Err(format!("movel has no argument {other:?}")),
        }
    }
    if !(a > 0.0 && v > 0.0) {
        return Err(format!(
            "movel needs a positive acceleration and speed, not a={a}, v={v}"
        ));
    }
    Ok((a, v))
}

/// The name of a `def NAME():` line, which must be an identifier with an empty parameter list
/// and the colon.
fn definition(rest: &str) -> Result<String, String> {
    let name = rest
        .trim()
        .strip_suffix(':')
        .and_then(|r| r.trim_end().strip_suffix("()"))
        .map(str::trim)
        .ok_or_else(|| format!("a program is defined as `def name():`, not `def {rest}`"))?;
    let mut chars = name.chars();
    let identifier = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !identifier {
        return Err(format!("{name:?} is not a program name"));
    }
    Ok(name.to_string())
}

/// Parses one program's text (the 1-based line of an error is in the message).
pub fn parse_program(text: &str) -> Result<Program, (i32, String)> {
    let mut name = None;
    let mut commands = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i as i32 + 1;
        let l = line.trim();
        if l.is_empty() || l == "end" || l.starts_with('#') {
            continue;
        }
        if let Some(rest) = l.strip_prefix("def ") {
            if name.is_some() || !commands.is_empty() {
                return Err((line_no, "a program holds one definition, first".into()));
            }
            name = Some(definition(rest).map_err(|e| (line_no, e))?);
        } else if let Some(args) = l.strip_prefix("movel(").and_then(|a| a.strip_suffix(')')) {
            let open = args
                .find("p[")
                .ok_or((line_no, "movel needs a pose p[…]".into()))?;
            if !args[..open].trim().is_empty() {
                return Err((line_no, "movel's first argument is the pose p[…]".into()));
            }
            let close = args.find(']').ok_or((line_no, "unclosed pose".into()))?;
            let coords: Vec<f64> = args[open + 2..close]
                .split(',')
                .map(number)
                .collect::<Result<_, _>>()
                .map_err(|e| (line_no, e))?;
            let pose: [f64; 6] = coords
                .try_into()
                .map_err(|_| (line_no, "a pose has six numbers".to_string()))?;
            let (acceleration, speed) =
                move_arguments(&args[close + 1..]).map_err(|e| (line_no, e))?;
            commands.push(Command::MoveLinear {
                pose,
                acceleration,
                speed,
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
            commands.push(Command::Stop { deceleration });
        } else {
            return Err((line_no, format!("unsupported statement: {l}")));
        }
    }
    if commands.is_empty() {
        return Err((1, "no movel or stopl in the program".to_string()));
    }
    Ok(Program { name, commands })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statements_come_in_order_and_what_the_model_lacks_is_refused_with_its_line() {
        let two = "def p():\n  movel(p[0.1,0,0,0,0,0], a=1, v=0.2)\n  stopl(2)\nend\n";
        let p = parse_program(two).unwrap();
        assert_eq!(p.name.as_deref(), Some("p"));
        assert_eq!(p.commands.len(), 2);
        assert!(matches!(p.commands[1], Command::Stop { deceleration } if deceleration == 2.0));
        for (text, line) in [
            // URScript defines a program as `def name():`.
            ("def p:\n  stopl(1)\nend\n", 1),
            ("def p()\n  stopl(1)\nend\n", 1),
            ("def 2p():\n  stopl(1)\nend\n", 1),
            ("def p():\n  movel(p[0,0,0,0,0,0], a=0, v=0.2)\nend\n", 2),
            (
                "def p():\n  movel(p[0,0,0,0,0,0], a=1, v=0.2, r=0.01)\nend\n",
                2,
            ),
            (
                "def p():\n  movel(p[0,0,0,0,0,0], a=1, v=0.2, t=2)\nend\n",
                2,
            ),
            ("def p():\n  movel(p[0,0,0,0,0,0], q=1)\nend\n", 2),
            (
                "def p():\n  movel(p[0,0,0,0,0,0], a=1, v=0.2)\n  sleep(1)\nend\n",
                3,
            ),
        ] {
            let (at, why) = parse_program(text).unwrap_err();
            assert_eq!(at, line, "{text:?}: {why}");
        }
        // Positional arguments in URScript's order a, v, t, r.
        let p = parse_program("movel(p[0,0,0,0,0,0], 0.5, 0.1, 0, 0)\n").unwrap();
        assert!(matches!(
            p.commands[0],
            Command::MoveLinear { acceleration, speed, .. } if acceleration == 0.5 && speed == 0.1
        ));
        assert!(parse_program("movel(p[0,0,0,0,0,0], a=0.5, 0.1)\n").is_err());
        // The defaults, and t = r = 0, are what a controller takes too.
        let p = parse_program("movel(p[0,0,0,0,0,0], t=0, r=0)\n").unwrap();
        assert_eq!(
            p.commands[0],
            Command::MoveLinear {
                pose: [0.0; 6],
                acceleration: 1.2,
                speed: 0.25
            }
        );
    }
}
