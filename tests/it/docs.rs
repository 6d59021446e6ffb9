//! The user-facing documents: the README renders as intended, and no document names a file
//! that is not in the repository.
//!
//! Regression (issue 13): a closing code fence followed by text (```` ``` The second````)
//! kept the README's code block open and swallowed the next three sections; and the README,
//! the help and the report cited a specification file (MODEL.md) that users do not have.

use std::path::{Path, PathBuf};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn user_docs() -> Vec<PathBuf> {
    let mut docs = vec![repo("README.md")];
    for e in std::fs::read_dir(repo("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            docs.push(p);
        }
    }
    docs.sort();
    docs
}

/// CommonMark: a fence line is three or more backticks plus an info string on opening; a
/// closing fence may carry nothing after the backticks. Returns the faults.
fn fence_faults(text: &str) -> Vec<String> {
    let mut faults = Vec::new();
    let mut open: Option<(usize, usize)> = None; // (line, fence length)
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let indent = line.len() - t.len();
        let ticks = t.chars().take_while(|&c| c == '`').count();
        if ticks < 3 || indent > 3 {
            continue;
        }
        let rest = &t[ticks..];
        match open {
            None => {
                if rest.contains('`') {
                    continue; // inline code, not a fence
                }
                open = Some((i + 1, ticks));
            }
            Some((_, len)) if ticks >= len => {
                if !rest.trim().is_empty() {
                    faults.push(format!(
                        "line {}: text after a closing fence does not close it: {line:?}",
                        i + 1
                    ));
                } else {
                    open = None;
                }
            }
            Some(_) => {}
        }
    }
    if let Some((line, _)) = open {
        faults.push(format!("line {line}: code block never closed"));
    }
    faults
}

#[test]
fn every_code_fence_closes() {
    for doc in user_docs() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let faults = fence_faults(&text);
        assert!(faults.is_empty(), "{}: {faults:?}", doc.display());
    }
    assert_eq!(
        fence_faults("```sh\nx\n``` The second\nmore\n"),
        [
            "line 3: text after a closing fence does not close it: \"``` The second\"",
            "line 1: code block never closed"
        ]
    );
}

#[test]
fn readme_and_model_doc_cite_only_shipped_files() {
    for doc in [repo("README.md"), repo("docs/model.md")] {
        let text = std::fs::read_to_string(&doc).unwrap();
        assert!(
            !text.contains("MODEL.md"),
            "{} cites MODEL.md",
            doc.display()
        );
        assert!(
            !text.contains("ens.toml"),
            "{} names ens.toml",
            doc.display()
        );
        assert!(
            !text.contains("the issue"),
            "{} speaks of an issue, not of the product",
            doc.display()
        );
        // every `path/with.ext` in backticks that looks like a repository path exists
        for (i, piece) in text.split('`').enumerate() {
            if i % 2 == 0 {
                continue;
            }
            let p = piece.trim();
            let rooted = [
                "examples/",
                "data/",
                "docs/",
                "src/",
                "crates/",
                "tools/",
                "benches/",
            ]
            .iter()
            .any(|r| p.starts_with(r));
            if rooted && !p.contains(' ') && !p.contains('*') && !p.contains('<') {
                let p = p.split(['#', ':']).next().unwrap();
                assert!(
                    repo(p).exists(),
                    "{} names {p}, which is not in the repository",
                    doc.display()
                );
            }
        }
    }
}

#[test]
fn the_model_doc_keeps_the_specification_section_numbers() {
    let text = std::fs::read_to_string(repo("docs/model.md")).unwrap();
    let titles = [
        "## 1. Frames, sign conventions, state",
        "## 2. Soil",
        "## 3. Compaction resistances",
        "## 4. Drill-pipe torque",
        "## 5. Forces and moments",
        "## 6. Dynamics",
        "## 7. Passive soil: the hybrid rules",
        "## 8. Constants",
        "## 9. Output vocabulary",
        "## 10. The paper's studies",
        "## 11. Verification cases",
        "## 12. Known open problems",
        "## 13. Closure options",
    ];
    let mut at = 0;
    for t in titles {
        let found = text[at..]
            .find(t)
            .unwrap_or_else(|| panic!("docs/model.md lacks {t:?} after §{at}"));
        at += found + t.len();
    }
    // the README's anchors into it
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    for anchor in [
        "docs/model.md#8-constants",
        "docs/model.md#11-verification-cases",
    ] {
        if readme.contains(anchor) {
            let slug = anchor.split('#').nth(1).unwrap();
            let heading = text
                .lines()
                .filter(|l| l.starts_with("## "))
                .map(|l| github_slug(&l[3..]))
                .any(|s| s == slug);
            assert!(heading, "README links {anchor}, which has no heading");
        }
    }
}

/// GitHub's heading anchor: lower case, punctuation other than `-` and `_` removed, spaces to
/// `-`.
fn github_slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

#[test]
fn cite_model_script_rewrites_references() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("x.rs");
    std::fs::write(
        &f,
        "/// MODEL.md §8 and (MODEL.md §1-§7), MODEL.md's table, \"MODEL.md \\u00a710\", XMODEL.md\n",
    )
    .unwrap();
    let script = repo("tools/cite-model.sh");
    let o = std::process::Command::new("bash")
        .arg(&script)
        .arg(&f)
        .current_dir(repo(""))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&f).unwrap(),
        "/// docs/model.md §8 and (docs/model.md §1-§7), docs/model.md's table, \
         \"docs/model.md \\u00a710\", XMODEL.md\n"
    );
    let o = std::process::Command::new("bash")
        .arg(&script)
        .arg("--check")
        .arg(&f)
        .output()
        .unwrap();
    assert!(o.status.success(), "nothing left to rewrite");
}
