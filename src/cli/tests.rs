//! The command line's grammar: clap's own consistency checks, and usage
//! errors (exit 2) for values no command can run with.

use clap::CommandFactory;
use clap::Parser;
use clap::error::ErrorKind;

use crate::Cli;

#[test]
fn the_grammar_is_consistent() {
    Cli::command().debug_assert();
}

#[test]
fn zero_or_negative_counts_are_usage_errors() {
    for args in [
        &["tagan", "catch", "--nominal", "--trials", "0"][..],
        &["tagan", "catch", "--nominal", "--trials=-2"],
        &["tagan", "demo", "--frames", "0"],
        &["tagan", "demo", "--trials", "0"],
        &["tagan", "synth", "--out", "x", "--frames", "0"],
    ] {
        let Err(e) = Cli::try_parse_from(args) else {
            panic!("{args:?} parsed");
        };
        assert_eq!(e.kind(), ErrorKind::ValueValidation, "{args:?}");
        assert_eq!(e.exit_code(), 2);
    }
}

#[test]
fn old_spellings_of_choices_still_parse() {
    for args in [
        &[
            "tagan",
            "calibrate",
            "--captures",
            "c",
            "--model",
            "fisheye",
        ][..],
        &["tagan", "calibrate", "--captures", "c", "--hand-eye", "cad"],
        &[
            "tagan",
            "calibrate",
            "camera",
            "--board",
            "9x6",
            "--square",
            "0.02",
            "--model",
            "kb",
        ],
    ] {
        assert!(Cli::try_parse_from(args).is_ok(), "{args:?}");
    }
    let bad = [
        "tagan",
        "calibrate",
        "--captures",
        "c",
        "--model",
        "pinhole",
    ];
    let Err(e) = Cli::try_parse_from(bad) else {
        panic!("pinhole parsed");
    };
    // `--model` takes `auto` or a lens model: refused by its parser, a
    // usage error that lists every choice.
    assert_eq!(e.kind(), ErrorKind::ValueValidation);
    let text = e.to_string();
    for name in [
        "brown5",
        "kannala-brandt",
        "opencv8",
        "double-sphere",
        "eucm",
        "auto",
    ] {
        assert!(text.contains(name), "{text}");
    }
}
