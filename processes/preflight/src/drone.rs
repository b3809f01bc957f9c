//! The drone's items: it answers `command`, its battery is charged enough, its state
//! packets arrive at about 10 Hz. Over the Tello's own UDP protocol, as the link speaks it.

use std::time::{Duration, Instant};

use tello_link::LinkConfig;
use tello_protocol::{Command, Event, Query, Reply, TelloClient};

use crate::checklist::Check;
use crate::preflight_config::PreflightConfig;

const ANSWERS: &str = "drone answers `command`";
const BATTERY: &str = "battery charged";
const STATE: &str = "state packets at ~10 Hz";

/// The drone's three items (the later ones fail as unchecked when it does not answer).
pub fn check_drone(link: &LinkConfig, cfg: &PreflightConfig) -> Vec<Check> {
    let mut client = match TelloClient::open(link.client()) {
        Ok(c) => c,
        Err(e) => {
            let why = format!(
                "cannot open the link's sockets ({e}): is a tello_link (or another program) \
                 already bound to {}?",
                link.state_bind
            );
            return vec![
                Check::fail(ANSWERS, why),
                Check::fail(BATTERY, "not checked: no link"),
                Check::fail(STATE, "not checked: no link"),
            ];
        }
    };
    let timeout = Duration::from_secs_f64(link.reply_timeout_s);
    let mut events = Vec::new();
    let mut ask = |client: &mut TelloClient, command| {
        client.request(
            command,
            link.handshake_attempts,
            timeout,
            &mut events,
            || false,
        )
    };
    let answers = match ask(&mut client, Command::Sdk) {
        Ok(Some(Reply::Ok)) => Check::pass(ANSWERS, format!("{} answered ok", link.drone)),
        Ok(Some(other)) => Check::fail(
            ANSWERS,
            format!("{} answered {other:?} to `command`", link.drone),
        ),
        Ok(None) => Check::fail(
            ANSWERS,
            format!(
                "no answer from {} after {} tries of {timeout:?}: is the drone on, and this \
                 machine on its Wi-Fi (TELLO-…)?",
                link.drone, link.handshake_attempts
            ),
        ),
        Err(e) => Check::fail(ANSWERS, format!("sending to {}: {e}", link.drone)),
    };
    if answers.failed() {
        return vec![
            answers,
            Check::fail(BATTERY, "not checked: the drone does not answer"),
            Check::fail(STATE, "not checked: the drone does not answer"),
        ];
    }
    let battery = match ask(&mut client, Command::Read(Query::Battery)) {
        Ok(Some(Reply::Value(v))) => battery_verdict(&v, link.min_battery_pct),
        Ok(other) => Check::fail(BATTERY, format!("`battery?` answered {other:?}")),
        Err(e) => Check::fail(BATTERY, format!("asking `battery?`: {e}")),
    };
    vec![answers, battery, state_rate(&mut client, cfg)]
}

/// The battery's verdict on the `battery?` answer `value` against `min_pct`.
fn battery_verdict(value: &str, min_pct: f64) -> Check {
    match value.trim().parse::<f64>() {
        Ok(pct) if pct >= min_pct => Check::pass(
            BATTERY,
            format!("{pct:.0} % (the mission's minimum is {min_pct:.0} %)"),
        ),
        Ok(pct) => Check::fail(
            BATTERY,
            format!(
                "{pct:.0} % is below the mission's minimum of {min_pct:.0} % \
                 ([tello_link] min_battery_pct): charge or swap the battery"
            ),
        ),
        Err(_) => Check::fail(
            BATTERY,
            format!("`battery?` answered {value:?}, not a number"),
        ),
    }
}

/// Counts state packets for `state_s` (after `command`, the drone streams them).
fn state_rate(client: &mut TelloClient, cfg: &PreflightConfig) -> Check {
    let mut events = Vec::new();
    let start = Instant::now();
    let mut packets = 0u64;
    // The rate between the first packet and the last (the stream may start late).
    let mut span: Option<(Instant, Instant)> = None;
    while start.elapsed().as_secs_f64() < cfg.state_s {
        events.clear();
        let now = Instant::now();
        client.poll(now, &mut events);
        for _ in events.iter().filter(|e| matches!(e, Event::State(_))) {
            packets += 1;
            span = Some(span.map_or((now, now), |(first, _)| (first, now)));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let hz = match span {
        Some((a, b)) if b > a => (packets - 1) as f64 / (b - a).as_secs_f64(),
        _ => 0.0,
    };
    let addr = client
        .state_addr()
        .map_or_else(|_| "the state port".to_owned(), |a| a.to_string());
    if hz >= cfg.min_state_hz {
        Check::pass(STATE, format!("{hz:.1} Hz on {addr}"))
    } else if packets == 0 {
        Check::fail(
            STATE,
            format!(
                "none on {addr} in {:.1} s: the drone sends state to port 8890 of the machine \
                 that sent `command`; a firewall may drop it",
                cfg.state_s
            ),
        )
    } else {
        Check::fail(
            STATE,
            format!(
                "{hz:.1} Hz on {addr}, below {:.0} Hz: a weak Wi-Fi link loses packets; move \
                 closer or away from other networks",
                cfg.min_state_hz
            ),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checklist::Verdict;

    #[test]
    fn the_battery_verdict_names_the_minimum() {
        assert!(matches!(
            battery_verdict("87", 20.0).verdict,
            Verdict::Pass(_)
        ));
        let low = battery_verdict("15", 20.0);
        assert!(
            matches!(&low.verdict, Verdict::Fail(t) if t.contains("15 % is below") && t.contains("20 %")),
            "{low:?}"
        );
        assert!(battery_verdict("ok", 20.0).failed());
    }
}
