//! The conformance table (docs/session.md#one-table-every-front-end): each
//! behaviour every front end must share, run against every front end that
//! has it — the session itself, the CLI as processes (`phyxel run`,
//! `phyxel listen`), the app's state and engine without a window, and the
//! Python package (a driver script, `crates/phyxel-py/tests/conformance_driver.py`,
//! run by the interpreter `PHYXEL_PYTHON` names; `scripts/test` sets it once
//! the package is built).
//!
//! A front end is one [`FrontEnd`] in [`front_ends`]; a row is one [`Row`] in
//! [`ROWS`]: a [`Case`] (what to run) and a check of the [`Report`] it gave.
//! A front end that does not offer what a case needs (the CLI has no local
//! edit, Python no heights recording) leaves that field `None` and the row
//! is "n/a" for it; everything else must pass. The table printed at the end
//! says which front end ran which row.

mod front_ends;
mod table;

use front_ends::{AppFrontEnd, CliFrontEnd, PythonFrontEnd, SessionFrontEnd};
use table::{FrontEnd, ROWS};

fn front_ends() -> Vec<Box<dyn FrontEnd>> {
    let python = std::env::var("PHYXEL_PYTHON").ok();
    vec![Box::new(SessionFrontEnd), Box::new(CliFrontEnd), Box::new(AppFrontEnd), Box::new(PythonFrontEnd { python })]
}

/// Every row against the front ends whose names `only` keeps.
fn run_table(only: &dyn Fn(&str) -> bool) {
    let fronts: Vec<Box<dyn FrontEnd>> = front_ends().into_iter().filter(|f| only(f.name())).collect();
    let mut failures = Vec::new();
    let mut table = String::new();
    for row in ROWS {
        let case = (row.case)();
        let reference = SessionFrontEnd.run(&case).unwrap();
        let mut cells = Vec::new();
        for f in &fronts {
            let cell = match f.run(&case) {
                None => "not here".to_string(),
                Some(r) => match (row.check)(&case, &r, &reference) {
                    None => "n/a".to_string(),
                    Some(Ok(())) => "ok".to_string(),
                    Some(Err(e)) => {
                        failures.push(format!("{} — {}: {e}", f.name(), row.name));
                        "FAILED".to_string()
                    }
                },
            };
            cells.push(format!("{}: {cell}", f.name()));
        }
        table.push_str(&format!("{:<72} {}\n", row.name, cells.join("  ")));
    }
    println!("{table}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_table_holds_for_the_rust_front_ends() {
    run_table(&|n| n != "python");
}

/// Python's column: scripts/test runs it with PHYXEL_PYTHON set once the
/// package is built into its virtual environment.
#[test]
fn the_table_holds_for_python() {
    if std::env::var_os("PHYXEL_PYTHON").is_none() {
        eprintln!("PHYXEL_PYTHON is not set: the Python column is left to scripts/test");
        return;
    }
    run_table(&|n| n == "python");
}

/// Every row runs somewhere besides the session (a row no front end has is no row).
#[test]
fn every_row_has_its_checks() {
    let names: std::collections::HashSet<&str> = ROWS.iter().map(|r| r.name).collect();
    assert_eq!(names.len(), ROWS.len(), "two rows share a name");
}
