//! The README and `docs/` against the repository: every number of the README's results table is
//! in the file it names (and the quick commands print it), every relative link points at a file
//! that exists, and no page cites notes that are not in the repository.

use crate::util::run_in;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The numbers in `text` (`7.31`, `99.6`, `−6.3` read as `6.3`).
fn numbers(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for c in text.chars().chain(std::iter::once(' ')) {
        if c.is_ascii_digit() || (c == '.' && !cur.is_empty()) {
            cur.push(c);
        } else if !cur.is_empty() {
            out.push(cur.trim_end_matches('.').to_string());
            cur.clear();
        }
    }
    out
}

/// The rows of the README's table between `<!-- numbers -->` and `<!-- /numbers -->`:
/// (command, expected, recorded-in file, time).
fn table(readme: &str) -> Vec<[String; 4]> {
    let a = readme
        .find("<!-- numbers -->")
        .expect("README: <!-- numbers --> marker");
    let b = readme
        .find("<!-- /numbers -->")
        .expect("README: <!-- /numbers --> marker");
    readme[a..b]
        .lines()
        .filter(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            let c: Vec<&str> = l.split('|').map(str::trim).collect();
            assert!(c.len() >= 7, "README numbers row has too few cells: {l}");
            let unquote = |s: &str| s.trim_matches('`').to_string();
            [
                unquote(c[2]),
                c[3].to_string(),
                unquote(c[4]),
                c[5].to_string(),
            ]
        })
        .collect()
}

#[test]
fn every_readme_number_is_in_the_file_it_names_and_quick_commands_print_it() {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let rows = table(&readme);
    assert!(rows.len() >= 5, "README numbers table: {} rows", rows.len());
    let mut ran = 0;
    for [command, expected, file, time] in &rows {
        let text = std::fs::read_to_string(Path::new(ROOT).join(file))
            .unwrap_or_else(|e| panic!("README cites `{file}` for `{expected}`: {e}"));
        let want = numbers(expected);
        assert!(
            !want.is_empty(),
            "README row `{command}`: no number in `{expected}`"
        );
        for n in &want {
            assert!(
                text.contains(n.as_str()),
                "README says `{expected}` from `{file}`, which has no `{n}`"
            );
        }
        let args: Vec<&str> = command.split_whitespace().collect();
        assert_eq!(args[0], "shearguard", "README command `{command}`");
        if time.starts_with('<') {
            // Quick enough to run here: the command prints the numbers itself.
            let out = run_in(Path::new(ROOT), &args[1..]);
            assert!(out.status.success(), "`{command}` failed: {out:?}");
            let stdout = String::from_utf8_lossy(&out.stdout);
            for n in &want {
                assert!(
                    stdout.contains(n.as_str()),
                    "`{command}` no longer prints `{n}`:\n{stdout}"
                );
            }
            ran += 1;
        } else {
            // The subcommand and its options exist.
            let out = run_in(Path::new(ROOT), &[args[1], "--help"]);
            assert!(
                out.status.success(),
                "`shearguard {} --help` failed",
                args[1]
            );
            let help = String::from_utf8_lossy(&out.stdout);
            for opt in args.iter().filter(|a| a.starts_with("--")) {
                assert!(
                    help.contains(opt),
                    "`{command}`: `shearguard {}` has no {opt}",
                    args[1]
                );
            }
        }
    }
    assert!(ran >= 2, "the quick commands ran: {ran}");
}

/// The Markdown pages a reader meets: the README, ARCHITECTURE, CHANGELOG and `docs/`.
fn pages() -> Vec<PathBuf> {
    let root = Path::new(ROOT);
    let mut v: Vec<PathBuf> = [
        "README.md",
        "ARCHITECTURE.md",
        "CHANGELOG.md",
        "policies/REPORT.md",
    ]
    .iter()
    .map(|p| root.join(p))
    .collect();
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            v.push(p);
        }
    }
    v
}

#[test]
fn every_relative_link_of_the_docs_points_at_a_file() {
    let mut bad = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        let dir = page.parent().unwrap();
        let mut rest = text.as_str();
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let end = rest.find(')').unwrap_or(rest.len());
            let target = &rest[..end];
            rest = &rest[end..];
            if target.contains("://") || target.starts_with('#') || target.starts_with("mailto:") {
                continue;
            }
            let file = target.split('#').next().unwrap();
            if !dir.join(file).exists() {
                bad.push(format!("{}: ]({target})", page.display()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "links to missing files:\n{}",
        bad.join("\n")
    );
}

#[test]
fn no_page_cites_notes_that_are_not_in_the_repository() {
    let mut bad = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        for (n, line) in text.lines().enumerate() {
            let l = line.to_lowercase();
            if l.contains("shared/reference") || l.contains("design.md") {
                bad.push(format!("{}:{}: {line}", page.display(), n + 1));
            }
            if l.find("issue ")
                .is_some_and(|i| l[i + 6..].starts_with(|c: char| c.is_ascii_digit()))
            {
                bad.push(format!("{}:{}: {line}", page.display(), n + 1));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "citations a reader cannot follow:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_number_reader_reads_decimals_and_ignores_signs() {
    assert_eq!(numbers("α 7.31°, L/D 8.82."), vec!["7.31", "8.82"]);
    assert_eq!(numbers("99.6 % [97.9, 99.9]"), vec!["99.6", "97.9", "99.9"]);
    assert_eq!(numbers("−6.3 m"), vec!["6.3"]);
}
