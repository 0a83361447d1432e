//! Every problem of a site file at once, each with its line: what `tsloc check` reports, without
//! touching a device. [`SessionConfig::from_toml`] stops at the first problem (a session must
//! not start with any); a person fixing a file wants them all.
//!
//! Three passes, each as far as the file allows: the TOML syntax (every error the parser
//! recovers from), the sections' fields (unknown, missing, of the wrong type — one section at a
//! time, a refused field taken out and the section read again), and the checks of
//! [`SessionConfig::problems`] (ranges, addresses, the envelope, consistency) once every section
//! reads. Lines come from the parser's spans of the keys and values the problems name.

use serde::Serialize;
use toml::de::{DeTable, DeValue};

use crate::site::{
    LocalizeSection, MAX_SITE_FILE_BYTES, MonitorSection, NetworkSection, RobotSection,
    SessionConfig, SiteError, SiteErrorKind, StationSection, TaskSection,
};

/// One problem of a site file, where it is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Located {
    /// 1-based line (0: the file as a whole).
    pub line: usize,
    /// 1-based column (0 with line 0).
    pub column: usize,
    /// The kind of problem.
    pub kind: SiteErrorKind,
    /// The field's key as the file writes it (`station.baud`, `task.targets[2]`); empty for
    /// the file as a whole.
    pub key: String,
    /// The problem in words.
    pub message: String,
}

/// The most problems one field's section yields before the rest of it is left unread.
const MAX_PER_SECTION: usize = 64;

/// Every problem of the site file `text`, in file order (none: `tsloc localize` takes it). The
/// checks of values (ranges, addresses, the envelope) run once every field reads: while one
/// does not, [`Checked::values_checked`] is false.
pub fn check_site(text: &str) -> Vec<Located> {
    check_site_fully(text).problems
}

/// What [`check_site_fully`] found.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Checked {
    /// Every problem, in file order.
    pub problems: Vec<Located>,
    /// Whether the values were checked too (every field read).
    pub values_checked: bool,
}

/// [`check_site`], saying whether the values were checked.
pub fn check_site_fully(text: &str) -> Checked {
    let (problems, values_checked) = problems_of(text);
    Checked {
        problems,
        values_checked,
    }
}

fn problems_of(text: &str) -> (Vec<Located>, bool) {
    if text.len() > MAX_SITE_FILE_BYTES {
        return (
            vec![at_file(SiteError::new(
                SiteErrorKind::TooLarge,
                "",
                format!(
                    "{} bytes, more than the {MAX_SITE_FILE_BYTES} a site file may have",
                    text.len()
                ),
            ))],
            false,
        );
    }
    let (document, syntax) = DeTable::parse_recoverable(text);
    if !syntax.is_empty() {
        let mut found: Vec<Located> = syntax
            .iter()
            .map(|e| {
                let (line, column) = e
                    .span()
                    .map_or((0, 0), |span| line_and_column(text, span.start));
                Located {
                    line,
                    column,
                    kind: SiteErrorKind::Syntax,
                    key: String::new(),
                    message: e.message().to_string(),
                }
            })
            .collect();
        found.dedup();
        return (found, false);
    }
    let spans = Spans {
        text,
        root: document.get_ref(),
    };
    let Ok(table) = text.parse::<toml::Table>() else {
        let whole = SiteError::new(SiteErrorKind::Syntax, "", "the file does not read as TOML");
        return (vec![at_file(whole)], false);
    };
    let mut found = Vec::new();
    let mut all_read = true;
    for (name, _) in &table {
        if !SECTIONS.iter().any(|(section, _)| section == name) {
            all_read = false;
            found.push(spans.locate(SiteError::new(
                SiteErrorKind::Syntax,
                name.as_str(),
                format!(
                    "unknown section [{name}]: a site file has {}",
                    SECTIONS
                        .iter()
                        .map(|(s, _)| format!("[{s}]"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )));
        }
    }
    for (name, read) in SECTIONS {
        match table.get(name) {
            Some(value) => {
                let problems = read(name, value.clone());
                all_read &= problems.is_empty();
                found.extend(problems.into_iter().map(|p| spans.locate(p)));
            }
            None if REQUIRED.contains(&name) => {
                all_read = false;
                found.push(at_file(SiteError::new(
                    SiteErrorKind::Syntax,
                    name,
                    format!("the section [{name}] is missing"),
                )));
            }
            None => {}
        }
    }
    if all_read {
        // The table already read, not the text again.
        match toml::Value::Table(table).try_into::<SessionConfig>() {
            Ok(config) => found.extend(config.problems().into_iter().map(|p| spans.locate(p))),
            Err(e) => found.push(at_file(SiteError::new(
                SiteErrorKind::Syntax,
                "",
                e.message().to_string(),
            ))),
        }
    }
    // One report per field: the first problem found with it.
    let mut seen = std::collections::HashSet::new();
    found.retain(|p| p.key.is_empty() || seen.insert(p.key.clone()));
    found.sort_by_key(|p| (p.line, p.column));
    (found, all_read)
}

/// The sections a site file must have.
const REQUIRED: [&str; 3] = ["station", "robot", "task"];

/// Reads one section's value; the problems of its fields.
type ReadSection = fn(&str, toml::Value) -> Vec<SiteError>;

/// Every section, with what reads it.
const SECTIONS: [(&str, ReadSection); 6] = [
    ("station", read_fields::<StationSection>),
    ("robot", read_fields::<RobotSection>),
    ("task", read_fields::<TaskSection>),
    ("network", read_fields::<NetworkSection>),
    ("monitor", read_fields::<MonitorSection>),
    ("localize", read_fields::<LocalizeSection>),
];

/// A value for every field a section requires, only to read on past one that is missing or
/// refused (the values are never checked: a section with a problem is not).
const STAND_INS: &str = r#"
[station]
port = "stand-in"
instrument = "ts16"
position_in_base = [0.0, 0.0, 0.0]
base_x_hz_deg = 0.0
[robot]
vendor = "ur"
host = "stand-in"
speed = 0.1
[robot.workspace]
h = 0.0
r = 1.0
z_min = 0.0
[task]
targets = [[1.0, 0.0, 0.0]]
tolerance_mm = 1.0
point_sigma_mm = 1.0
[network]
setup = 0
stop = 0
prism_sigma_mm = 1.0
"#;

/// The problems of the fields of section `name` read as a `T`: a refused field is recorded and
/// taken out (an array's element: the whole array), a missing one recorded and stood in for,
/// and the section read again, until it reads.
fn read_fields<T: serde::de::DeserializeOwned>(
    name: &str,
    mut value: toml::Value,
) -> Vec<SiteError> {
    let stand_ins = STAND_INS
        .parse::<toml::Table>()
        .ok()
        .and_then(|t| t.get(name).cloned());
    let mut found = Vec::new();
    let mut removed: Vec<String> = Vec::new();
    for _ in 0..MAX_PER_SECTION {
        let Err(e) = serde_path_to_error::deserialize::<_, T>(value.clone()) else {
            break;
        };
        let message = e.inner().message().to_string();
        let mut path = e.path().to_string();
        if path == "." {
            path.clear();
        }
        // A field that is not in the section: its own key, where the path stops at its parent.
        if let Some(unknown) = backticked(&message, "unknown field `")
            && path.rsplit(['.', '[']).next() != Some(unknown)
        {
            path = join(&path, unknown);
        }
        if let Some(missing) = backticked(&message, "missing field `") {
            let key = join(&path, missing);
            // Missing because a refused field was taken out: already reported.
            if !removed.contains(&key) {
                let full = join(name, &key);
                found.push(SiteError::new(
                    SiteErrorKind::Syntax,
                    full.clone(),
                    format!("{full}: missing"),
                ));
            }
            let stood_in = stand_ins
                .as_ref()
                .and_then(|s| field(s, &key))
                .is_some_and(|v| insert(&mut value, &key, v.clone()));
            if stood_in {
                continue;
            }
            // Inside an array's element: the whole array goes, as for a refused element.
            match take_out(&mut value, &key) {
                Some(gone) => removed.push(gone),
                None => break,
            }
            continue;
        }
        let key = join(name, &path);
        found.push(SiteError::new(
            SiteErrorKind::Syntax,
            key.clone(),
            format!("{key}: {message}"),
        ));
        match take_out(&mut value, &path) {
            Some(gone) => removed.push(gone),
            None => break,
        }
    }
    found
}

/// Takes the field at `path` out of `value` (inside an array: the array, whose indices the
/// others' keys would no longer match); the key of what went, `None` when nothing could.
fn take_out(value: &mut toml::Value, path: &str) -> Option<String> {
    let steps = steps(path)?;
    // Inside an array: the array (the field before the first index); else the field itself.
    let kept = match steps.iter().position(|s| matches!(s, Step::Index(_))) {
        Some(first_index) => steps.get(..first_index)?,
        None => &steps[..],
    };
    let key = kept
        .iter()
        .map(|s| match s {
            Step::Field(f) => format!(".{f}"),
            Step::Index(i) => format!("[{i}]"),
        })
        .collect::<String>();
    let key = key.strip_prefix('.').unwrap_or(&key).to_string();
    remove(value, kept).then_some(key)
}

/// The value at `path` in `value`, fields only.
fn field<'a>(value: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    let mut at = value;
    for step in steps(path)? {
        at = match (step, at) {
            (Step::Field(f), toml::Value::Table(t)) => t.get(f)?,
            _ => return None,
        };
    }
    Some(at)
}

/// Puts `new` at `path` in `value` (fields only, tables made on the way); whether it could.
fn insert(value: &mut toml::Value, path: &str, new: toml::Value) -> bool {
    let Some(steps) = steps(path) else {
        return false;
    };
    let Some((Step::Field(last), parents)) = steps.split_last() else {
        return false;
    };
    let mut at = value;
    for step in parents {
        let (Step::Field(f), toml::Value::Table(t)) = (step, at) else {
            return false;
        };
        at = t
            .entry(f.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    match at {
        toml::Value::Table(t) => t.insert(last.to_string(), new).is_none(),
        _ => false,
    }
}

/// `parent.child`, or `child` at the top.
fn join(parent: &str, child: &str) -> String {
    match (parent.is_empty(), child.is_empty()) {
        (true, _) => child.to_string(),
        (_, true) => parent.to_string(),
        _ => format!("{parent}.{child}"),
    }
}

/// The text between `prefix` and the next backtick in `message`.
fn backticked<'a>(message: &'a str, prefix: &str) -> Option<&'a str> {
    let rest = message.split_once(prefix)?.1;
    rest.split_once('`').map(|(word, _)| word)
}

/// One step of a key: a field's name or an array's index.
#[derive(Debug, PartialEq)]
enum Step<'a> {
    Field(&'a str),
    Index(usize),
}

/// `workspace.h`, `targets[2]`, `ties[0].kind` as steps (`None` for a key it cannot read).
fn steps(key: &str) -> Option<Vec<Step<'_>>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (field, mut rest) = part.split_once('[').map_or((part, ""), |(f, r)| (f, r));
        if !field.is_empty() {
            out.push(Step::Field(field));
        }
        while !rest.is_empty() {
            let (index, after) = rest.split_once(']')?;
            out.push(Step::Index(index.parse().ok()?));
            rest = after.strip_prefix('[').unwrap_or(after);
        }
    }
    Some(out)
}

/// Takes the field at the end of `steps` out of `value`; whether there was one.
fn remove(value: &mut toml::Value, steps: &[Step<'_>]) -> bool {
    let Some((Step::Field(last), parents)) = steps.split_last() else {
        return false;
    };
    let mut at = value;
    for step in parents {
        let next = match (step, at) {
            (Step::Field(f), toml::Value::Table(t)) => t.get_mut(*f),
            (Step::Index(i), toml::Value::Array(a)) => a.get_mut(*i),
            _ => None,
        };
        let Some(next) = next else {
            return false;
        };
        at = next;
    }
    match at {
        toml::Value::Table(t) => t.remove(*last).is_some(),
        _ => false,
    }
}

/// The spans of a parsed file, to place a problem's key.
struct Spans<'a> {
    text: &'a str,
    root: &'a DeTable<'a>,
}

impl Spans<'_> {
    /// `problem` at the value its key names (or the nearest enclosing one found).
    fn locate(&self, problem: SiteError) -> Located {
        let start = steps(&problem.key).and_then(|steps| self.offset(&steps));
        let (line, column) = start.map_or((0, 0), |at| line_and_column(self.text, at));
        Located {
            line,
            column,
            kind: problem.kind,
            key: problem.key,
            message: problem.message,
        }
    }

    /// Where the deepest field along `steps` that the file writes is (its key; an array's
    /// element itself).
    fn offset(&self, steps: &[Step<'_>]) -> Option<usize> {
        let mut table = self.root;
        let mut array: Option<&toml::de::DeArray<'_>> = None;
        let mut best = None;
        for step in steps {
            let (key_start, value) = match (step, array) {
                (Step::Field(f), None) => {
                    let Some((key, value)) = table.iter().find(|(k, _)| k.get_ref().as_ref() == *f)
                    else {
                        // Not written (a missing field): where its table is.
                        return best;
                    };
                    (key.span().start, value)
                }
                (Step::Index(i), Some(a)) => {
                    let Some(value) = a.get(*i) else {
                        return best;
                    };
                    (value.span().start, value)
                }
                _ => return best,
            };
            best = Some(key_start);
            match value.get_ref() {
                DeValue::Table(t) => {
                    table = t;
                    array = None;
                }
                DeValue::Array(a) => array = Some(a),
                _ => array = None,
            }
        }
        best
    }
}

/// The 1-based line and column of byte `offset` in `text`.
fn line_and_column(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset.min(text.len())).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// `problem` for the file as a whole.
fn at_file(problem: SiteError) -> Located {
    Located {
        line: 0,
        column: 0,
        kind: problem.kind,
        key: problem.key,
        message: problem.message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = include_str!("../../../examples/localize/ur5e-geocom.toml");

    #[test]
    fn a_good_site_file_has_no_problem() {
        assert_eq!(check_site(GOOD), Vec::new());
    }

    #[test]
    fn every_problem_is_reported_at_once_with_its_line() {
        let text = "[station]\n\
                    port = \"\"\n\
                    instrument = \"ts16\"\n\
                    position_in_base = [-6.0, -2.0, 1.5]\n\
                    base_x_hz_deg = 75.0\n\
                    search_window_deg = 500.0\n\
                    \n\
                    [robot]\n\
                    vendor = \"ur\"\n\
                    host = \"10.0.0.2\"\n\
                    speed = 9.0\n\
                    max_speed = 0.25\n\
                    [robot.workspace]\n\
                    h = 0.16\n\
                    r = 0.85\n\
                    z_min = 0.05\n\
                    \n\
                    [task]\n\
                    targets = [[1.0, 0.0, 1.0], [1e9, 0.0, 0.0]]\n\
                    tolerance_mm = 3.0\n\
                    point_sigma_mm = 0.5\n";
        let found = check_site(text);
        let keys: Vec<(&str, usize)> = found.iter().map(|p| (p.key.as_str(), p.line)).collect();
        assert_eq!(
            keys,
            [
                ("station.port", 2),
                ("station.search_window_deg", 6),
                ("robot.speed", 11),
                ("task.targets[1]", 19),
            ],
            "{found:#?}"
        );
    }

    #[test]
    fn fields_that_do_not_read_are_all_named() {
        let text = GOOD
            .replace("baud = 19200", "baud = \"fast\"\ncolour = \"red\"")
            .replace("\nspeed = 0.25 ", "\nspeed = \"slow\" ");
        let found = check_site(&text);
        let keys: Vec<&str> = found.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(
            keys,
            ["station.baud", "station.colour", "robot.speed"],
            "{found:#?}"
        );
        let line_of = |needle: &str| text.lines().position(|l| l.contains(needle)).map(|i| i + 1);
        assert_eq!(found[0].line, line_of("baud = \"fast\"").unwrap_or(0));
        assert_eq!(found[1].line, line_of("colour").unwrap_or(0));
        assert_eq!(found[2].line, line_of("speed = \"slow\"").unwrap_or(0));
    }

    #[test]
    fn syntax_errors_and_missing_sections_are_reported() {
        let found = check_site("[station\nport = \n");
        assert!(!found.is_empty() && found.iter().all(|p| p.kind == SiteErrorKind::Syntax));
        assert_eq!(found[0].line, 1, "{found:#?}");
        let found = check_site("[station]\nport = \"x\"\n[extra]\na = 1\n");
        let keys = keys(&found);
        assert!(keys.contains(&"extra") && keys.contains(&"robot") && keys.contains(&"task"));
        assert!(keys.contains(&"station.instrument"), "{found:#?}");
    }

    fn keys(found: &[Located]) -> Vec<&str> {
        found.iter().map(|p| p.key.as_str()).collect()
    }

    #[test]
    fn every_missing_field_is_named_and_reading_goes_on_past_them() {
        let text = "[station]\nport = 5\n\n[robot]\nvendor = \"ur\"\nhost = \"h\"\nspeed = 0.1\n\
                    [robot.workspace]\nh = 1.0\nr = 1.0\nz_min = 0.0\n\n[task]\n\
                    targets = [[1.0, 2.0]]\ntolerance_mm = \"x\"\npoint_sigma_mm = 1.0\n\
                    obstacles = [{ min = [0.0, 0.0, 0.0] }]\npoints = \"six\"\n";
        let found = check_site(text);
        assert_eq!(
            keys(&found),
            [
                "station.instrument",
                "station.position_in_base",
                "station.base_x_hz_deg",
                "station.port",
                "task.targets[0]",
                "task.tolerance_mm",
                "task.obstacles[0].max",
                "task.points",
            ],
            "{found:#?}"
        );
        // The missing fields are the section's: at its header's line.
        assert!(found[..3].iter().all(|p| p.line == 1), "{found:#?}");
        assert_eq!(found[3].line, 2);
    }

    #[test]
    fn a_problem_is_not_repeated_by_the_checks_built_on_it() {
        let abb = GOOD
            .replace("vendor = \"ur\"", "vendor = \"abb\"")
            .replace("host = \"192.168.0.10\"", "host = \"\"");
        assert_eq!(keys(&check_site(&abb)), ["robot.host"]);
        let monitor = format!("{GOOD}\n[monitor]\nshift_mm = 0.0\n");
        assert_eq!(keys(&check_site(&monitor)), ["monitor.shift_mm"]);
        let points = GOOD.replace("points = 6", "points = 40");
        assert_eq!(keys(&check_site(&points)), ["task.points"]);
        let workspace = GOOD.replace("r = 0.85", "r = nan");
        assert_eq!(keys(&check_site(&workspace)), ["robot.workspace"]);
    }

    #[test]
    fn keys_read_as_steps() {
        assert_eq!(
            steps("network.ties[2].kind"),
            Some(vec![
                Step::Field("network"),
                Step::Field("ties"),
                Step::Index(2),
                Step::Field("kind")
            ])
        );
        assert_eq!(steps("a[x]"), None);
    }
}
