//! Every process's `tracing` output onto the bus as [`LogLine`]s, so a flight log holds what
//! each process said beside what it sent (Foxglove's Log panel shows them).
//!
//! A `tracing` layer ([`BusLogLayer`]) copies each event into a bounded queue; a thread with
//! a bus node of its own publishes them (an iceoryx2 port belongs to the thread that made
//! it, and events come from any thread). The queue fills before the bus is open, so a
//! process's first lines are published too. Best effort by design: a full queue drops the
//! line (stderr still has it), and logging never blocks the caller.

use std::fmt::Write as _;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use crossbeam_channel::{bounded, select, Receiver, Sender};
use shared_types::topics::LOG_LINE;
use shared_types::{LogLevel, LogLine, Text256, Text32, Text64};
use tracing::field::{Field, Visit};
use tracing_subscriber::layer::Context;

use crate::bus::{Bus, BusConfig};
use crate::side_thread::SideSlot;

/// Lines the queue holds: a process's start-up burst, and a second or so of a process that
/// logs in a loop.
const QUEUE_LINES: usize = 512;

struct Queue {
    lines: Sender<LogLine>,
    inbox: Receiver<LogLine>,
}

fn queue() -> &'static Queue {
    static QUEUE: OnceLock<Queue> = OnceLock::new();
    QUEUE.get_or_init(|| {
        let (lines, inbox) = bounded(QUEUE_LINES);
        Queue { lines, inbox }
    })
}

/// The `tracing` layer that queues each event as a [`LogLine`].
#[derive(Debug, Default)]
pub struct BusLogLayer;

fn level(l: tracing::Level) -> LogLevel {
    match l {
        tracing::Level::ERROR => LogLevel::Error,
        tracing::Level::WARN => LogLevel::Warning,
        tracing::Level::INFO => LogLevel::Info,
        _ => LogLevel::Debug,
    }
}

/// The last `max` bytes of `s`, cut at a character boundary (a source path's useful end).
fn tail(s: &str, max: usize) -> &str {
    let mut start = s.len().saturating_sub(max);
    while !s.is_char_boundary(start) {
        start += 1;
    }
    &s[start..]
}

/// Renders an event as `message key=value …`, the way the stderr format does.
struct Render<'a>(&'a mut String);

impl Visit for Render<'_> {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let rest = std::mem::take(self.0);
            let _ = write!(self.0, "{value:?}");
            self.0.push_str(&rest);
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0.insert_str(0, value);
        } else {
            let _ = write!(self.0, " {}={value}", field.name());
        }
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for BusLogLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        thread_local! {
            static TEXT: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
        }
        let meta = event.metadata();
        let mut line = LogLine {
            realtime_ns: crate::realtime_ns(),
            line: meta.line().unwrap_or(0),
            level: level(*meta.level()).to_wire(),
            file: Text64::new(tail(meta.file().unwrap_or(""), Text64::CAPACITY)),
            ..LogLine::default()
        };
        line.header.stamp_ns = crate::monotonic_ns();
        TEXT.with_borrow_mut(|text| {
            text.clear();
            event.record(&mut Render(text));
            line.message = Text256::new(text);
        });
        // A full queue drops the line: stderr has it.
        let _ = queue().lines.try_send(line);
    }
}

/// The thread that publishes the queued lines.
static FORWARDER: SideSlot = SideSlot::new();

/// The forwarding node's name: the process's, and this.
pub const NODE_SUFFIX: &str = ".log";

/// How long after a process's start its forwarding node opens (by default; the logger,
/// which starts first and has nothing urgent, opens it at once). The start is a process's
/// busiest moment, and for some its most urgent (a restarted link must hover the drone
/// within half a second of its predecessor's last command): the node, and the cleanup of
/// its dead predecessors, wait until it is over. What is logged meanwhile waits in the
/// queue; a process that ends sooner opens it then, to publish its last lines.
pub const OPEN_DELAY: Duration = Duration::from_secs(1);

/// Starts publishing this process's log lines on `cfg`'s bus, named `process`, from a
/// thread with a node of its own (`<process>.log`, opened `open_after` later, see
/// [`OPEN_DELAY`]). Returns at once; a node that cannot be opened is warned about (on
/// stderr), and the lines stay there. A second call does nothing.
pub fn start_forwarding(
    cfg: &BusConfig,
    process: &str,
    open_after: Duration,
) -> std::io::Result<()> {
    let Some(slot) = FORWARDER.vacant() else {
        return Ok(());
    };
    let (cfg, name) = (cfg.clone(), Text32::new(process));
    let node = format!("{process}{NODE_SUFFIX}");
    slot.spawn("log-forward", move |stopped| {
        let stopping = stopped.recv_timeout(open_after).is_ok();
        let opened = Bus::open(&cfg, &node).and_then(|bus| {
            // The forwarding nodes of killed predecessors (the process's own start
            // leaves them to this thread).
            let _ = bus.cleanup_dead_nodes();
            let publisher = bus.publisher(LOG_LINE)?;
            Ok((bus, publisher))
        });
        match opened {
            Ok((_bus, mut publisher)) => publish(&mut publisher, name, &stopped, stopping),
            Err(e) => tracing::warn!("log lines stay on stderr only: {e}"),
        }
    })
}

/// Publishes lines as they come until `stop` (at once if `stopping`), then the rest; keeps
/// the publisher a moment after a late line so the logger reads it (see [`crate::linger`]).
fn publish(
    publisher: &mut crate::Publisher<LogLine>,
    name: Text32,
    stop: &Receiver<()>,
    stopping: bool,
) {
    let inbox = &queue().inbox;
    let mut last_sent: Option<Instant> = None;
    let mut send = |mut line: LogLine| {
        line.process = name;
        line.header.step = line.header.stamp_ns / shared_types::CONTROL_PERIOD_NS;
        if publisher.send(line).is_ok() {
            last_sent = Some(Instant::now());
        }
    };
    if !stopping {
        loop {
            select! {
                recv(inbox) -> line => match line {
                    Ok(line) => send(line),
                    Err(_) => break,
                },
                recv(stop) -> _ => break,
            }
        }
    }
    while let Ok(line) = inbox.try_recv() {
        send(line);
    }
    if let Some(t) = last_sent {
        std::thread::sleep(crate::LINGER.saturating_sub(t.elapsed()));
    }
}

/// Publishes what is still queued and stops the forwarding thread (its node closes). The
/// end of [`crate::process_main`], after the process's last line.
pub fn stop_forwarding() {
    FORWARDER.stop();
}
