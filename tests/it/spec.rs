//! The typed specs (`telerun::app::spec`): each text parses to the value it names and prints
//! back as the same text; anything else is refused with the text and the accepted forms.

use std::fmt::Display;
use std::path::PathBuf;
use std::str::FromStr;

use telerun::app::{ClockKind, DeviceSpec, OperatorSpec, RobotBackend};

fn round_trip<T>(text: &str, value: T)
where
    T: FromStr<Err = telerun::app::SpecError> + Display + PartialEq + std::fmt::Debug,
{
    assert_eq!(text.parse::<T>().unwrap(), value, "{text}");
    assert_eq!(value.to_string(), text);
}

#[test]
fn every_spec_parses_and_prints_back_as_the_same_text() {
    round_trip("wall", ClockKind::Wall);
    round_trip("sim", ClockKind::Sim);
    round_trip("device", ClockKind::Device);
    round_trip("sim", RobotBackend::Sim);
    round_trip("shm:leg-1", RobotBackend::Shm("leg-1".into()));
    round_trip("virtual", DeviceSpec::Virtual);
    round_trip("shm:omega", DeviceSpec::Shm("omega".into()));
    round_trip("script", OperatorSpec::Script);
    round_trip("web", OperatorSpec::Web);
    round_trip(
        "file:recordings/a b.csv",
        OperatorSpec::File(PathBuf::from("recordings/a b.csv")),
    );
    // A colon inside the name belongs to the name.
    round_trip("shm:a:b", DeviceSpec::Shm("a:b".into()));
}

#[test]
fn other_texts_are_refused_with_the_text_and_the_forms() {
    for (error, text, forms) in [
        (ClockKind::from_str("fast").unwrap_err(), "fast", "`wall`"),
        (
            RobotBackend::from_str("shm:").unwrap_err(),
            "shm:",
            "`shm:NAME`",
        ),
        (
            DeviceSpec::from_str("Virtual").unwrap_err(),
            "Virtual",
            "`virtual`",
        ),
        (
            OperatorSpec::from_str("file:").unwrap_err(),
            "file:",
            "`file:PATH`",
        ),
        (
            OperatorSpec::from_str("script:x").unwrap_err(),
            "script:x",
            "`script`",
        ),
    ] {
        assert_eq!(error.text, text);
        let message = error.to_string();
        assert!(
            message.contains(&format!("`{text}`")) && message.contains(forms),
            "{message}"
        );
    }
}
