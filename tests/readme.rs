//! The README's quick start, run as written: each command of its `console` blocks, from a folder
//! that holds the checkout's scenarios, gives the output the README shows (`[..]` stands for what
//! varies from run to run, a line of `...` for lines left out).

mod support;

use std::time::Duration;

use support::root;

/// One command of a `console` block and the output the README shows for it.
struct Case {
    line: usize,
    args: Vec<String>,
    expected: String,
}

/// The commands of the README's `console` blocks.
fn cases(readme: &str) -> Vec<Case> {
    let mut cases: Vec<Case> = Vec::new();
    let mut in_console = false;
    for (i, line) in readme.lines().enumerate() {
        if line.starts_with("```") {
            in_console = line == "```console";
            continue;
        }
        if !in_console {
            continue;
        }
        if let Some(command) = line.strip_prefix("$ ") {
            let mut words = command.split_whitespace().map(str::to_string);
            assert_eq!(
                words.next().as_deref(),
                Some("emsus"),
                "README.md:{}: not emsus",
                i + 1
            );
            cases.push(Case {
                line: i + 1,
                args: words.collect(),
                expected: String::new(),
            });
        } else if let Some(case) = cases.last_mut() {
            case.expected.push_str(line);
            case.expected.push('\n');
        }
    }
    cases
}

#[test]
fn the_quick_start_runs_as_the_readme_says() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md reads");
    let cases = cases(&readme);
    assert!(
        cases.len() >= 3,
        "the quick start has {} commands",
        cases.len()
    );
    let dir = tempfile::tempdir().expect("temp dir");
    std::os::unix::fs::symlink(root().join("scenarios"), dir.path().join("scenarios"))
        .expect("scenarios linked");
    for case in &cases {
        eprintln!("README.md:{}: emsus {}", case.line, case.args.join(" "));
        snapbox::cmd::Command::new(env!("CARGO_BIN_EXE_emsus"))
            .args(&case.args)
            .current_dir(dir.path())
            .timeout(Duration::from_secs(120))
            .assert()
            .success()
            .stdout_eq(case.expected.as_str());
    }
}

#[test]
fn a_quick_start_case_holds_its_command_and_its_output() {
    let text = "```console\n$ emsus validate a.toml\nok: a\n```\n```sh\n$ emsus x\n```\n";
    let cases = cases(text);
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0].args, ["validate", "a.toml"]);
    assert_eq!(cases[0].expected, "ok: a\n");
}
