//! [`LogQueue`]: the logger's drain loop renders each message and queues it; a writer
//! thread of its own compresses and writes the file, so a slow or stalled disk never holds
//! up the bus. The queue is bounded: a message that finds it full is dropped and counted
//! (unbounded, a stalled disk would grow it until the machine runs out of memory; blocking,
//! the subscribers' buffers would overflow instead, on the bus). The rendered messages'
//! buffers come back from the writer to be reused: no allocation per message once warm.

use std::thread::JoinHandle;

use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use flight_log::{ChannelId, LogError, LogWriter, RunMetadata};

use crate::live::LiveView;
use shared_types::WireMessage;

/// Messages the queue holds by default: about 35 s of every topic at its nominal rate
/// (some 120 messages a second, the Foxglove points included).
pub const QUEUE_MESSAGES: usize = 4096;

/// Camera images queued or being encoded at most (each up to 230 kB at 320 × 240): the
/// message queue's bound would let a stalled disk hold a gigabyte of them.
pub const IMAGES_IN_FLIGHT: usize = 16;

/// How the writer encodes camera images, and where else it sends what it writes.
#[derive(Debug)]
pub struct WriterOptions {
    /// JPEG quality, 1–100.
    pub jpeg_quality: u8,
    /// The camera's name in each image (`frame_id`).
    pub frame_id: String,
    /// The live view: every message written goes to it too.
    pub live: Option<LiveView>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            jpeg_quality: 75,
            frame_id: "camera".into(),
            live: None,
        }
    }
}

/// Where a record goes in the log: its channel, sequence and times.
#[derive(Debug, Clone, Copy)]
struct Placement {
    channel: ChannelId,
    sequence: u32,
    log_time_ns: u64,
    publish_time_ns: u64,
}

/// One thing for the writer to do.
enum Record {
    Message {
        at: Placement,
        json: String,
    },
    /// A camera image, encoded here (JPEG is the writer's work, not the drain's).
    Image {
        at: Placement,
        /// Capture time, wall clock: the image's (and its annotations') timestamp.
        stamp_ns: u64,
        rgb: Vec<u8>,
        size: (usize, usize),
    },
    Flush,
    Metadata {
        name: String,
        entries: RunMetadata,
    },
}

/// What the writer thread hands back: the log (to be finished), and the error that stopped
/// it, if one did.
pub struct WriterEnd {
    /// The log, everything the writer took written into it.
    pub log: LogWriter,
    /// The write that failed (the disk full, say); nothing was written after it.
    pub error: Option<LogError>,
}

/// The queue into the writer thread.
pub struct LogQueue {
    records: Sender<Record>,
    buffers: Receiver<String>,
    images: Receiver<Vec<u8>>,
    thread: JoinHandle<WriterEnd>,
    dropped: u64,
}

/// The writer thread's ends of the queue.
struct WriterPorts {
    inbox: Receiver<Record>,
    recycle: Sender<String>,
    recycle_images: Sender<Vec<u8>>,
    gate: Option<Receiver<()>>,
    options: WriterOptions,
}

impl LogQueue {
    /// Moves `log` into a writer thread behind a queue of `capacity` messages.
    pub fn spawn(log: LogWriter, capacity: usize, options: WriterOptions) -> std::io::Result<Self> {
        Self::spawn_gated(log, capacity, options, None)
    }

    /// [`LogQueue::spawn`], the writer taking one token from `gate` before each record it
    /// takes off the queue (a disk as slow as the tokens come; a closed gate lets everything
    /// through): how tests stall the disk.
    pub fn spawn_gated(
        log: LogWriter,
        capacity: usize,
        options: WriterOptions,
        gate: Option<Receiver<()>>,
    ) -> std::io::Result<Self> {
        let capacity = capacity.max(1);
        let (records, inbox) = bounded(capacity);
        // Room for every buffer in flight, so the writer never blocks returning one.
        let (recycle, buffers) = bounded(capacity + 1);
        // The image buffers: all of them made now, an image dropped when none is free.
        let (recycle_images, images) = bounded(IMAGES_IN_FLIGHT);
        for _ in 0..IMAGES_IN_FLIGHT {
            let _ = recycle_images.try_send(Vec::new());
        }
        let ports = WriterPorts {
            inbox,
            recycle,
            recycle_images,
            gate,
            options,
        };
        let thread = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || write_all(log, &ports))?;
        Ok(Self {
            records,
            buffers,
            images,
            thread,
            dropped: 0,
        })
    }

    fn buffer(&self) -> String {
        self.buffers
            .try_recv()
            .unwrap_or_else(|_| String::with_capacity(512))
    }

    fn push(&mut self, record: Record) -> bool {
        match self.records.try_send(record) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped += 1;
                false
            }
        }
    }

    /// Queues `msg` on `channel`; false if it was dropped (the writer is behind, or has
    /// failed).
    pub fn message<T: WireMessage>(
        &mut self,
        channel: ChannelId,
        msg: &T,
        log_time_ns: u64,
    ) -> bool {
        let mut json = self.buffer();
        json.clear();
        msg.write_json(&mut json);
        let h = msg.header();
        self.push(Record::Message {
            at: Placement {
                channel,
                sequence: h.seq as u32,
                log_time_ns,
                publish_time_ns: h.stamp_ns,
            },
            json,
        })
    }

    /// Queues a message `render` writes as JSON (a Foxglove channel's); false if it was
    /// dropped.
    pub fn rendered(
        &mut self,
        channel: ChannelId,
        (sequence, log_time_ns, publish_time_ns): (u32, u64, u64),
        render: impl FnOnce(&mut String),
    ) -> bool {
        let mut json = self.buffer();
        json.clear();
        render(&mut json);
        self.push(Record::Message {
            at: Placement {
                channel,
                sequence,
                log_time_ns,
                publish_time_ns,
            },
            json,
        })
    }

    /// Queues a camera image that `fill` writes into a buffer (packed RGB8, returning its
    /// size) for the writer to encode; false if it was dropped (every image buffer is in
    /// flight: the writer is behind).
    pub fn image(
        &mut self,
        channel: ChannelId,
        (sequence, log_time_ns, publish_time_ns, stamp_ns): (u32, u64, u64, u64),
        fill: impl FnOnce(&mut Vec<u8>) -> (usize, usize),
    ) -> bool {
        let Ok(mut rgb) = self.images.try_recv() else {
            self.dropped += 1;
            return false;
        };
        let size = fill(&mut rgb);
        self.push(Record::Image {
            at: Placement {
                channel,
                sequence,
                log_time_ns,
                publish_time_ns,
            },
            stamp_ns,
            rgb,
            size,
        })
    }

    /// Asks the writer to flush what it has written (a chunk closed and on disk). Skipped
    /// while the queue is full: the writer is behind, and the next period asks again.
    pub fn flush(&mut self) {
        let _ = self.records.try_send(Record::Flush);
    }

    /// Queues a metadata record, waiting for room (it must not be lost: the run's loss
    /// record at the end).
    pub fn metadata(&mut self, name: &str, entries: RunMetadata) {
        // Refused only by a writer that has stopped, which `finish` reports.
        let _ = self.records.send(Record::Metadata {
            name: name.to_owned(),
            entries,
        });
    }

    /// Messages dropped so far because the queue was full or the writer had stopped.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Whether the writer thread has stopped (only a failed write stops it before
    /// [`LogQueue::finish`]).
    pub fn writer_stopped(&self) -> bool {
        self.thread.is_finished()
    }

    /// Lets the writer write everything queued, and takes the log back.
    pub fn finish(self) -> WriterEnd {
        let LogQueue {
            records, thread, ..
        } = self;
        // The queue closes: the writer ends after the last record.
        drop(records);
        match thread.join() {
            Ok(end) => end,
            // The writer panicked: there is no log to give back.
            Err(panic) => std::panic::resume_unwind(panic),
        }
    }
}

/// The writer thread: every record in order until the queue closes or a write fails.
fn write_all(mut log: LogWriter, ports: &WriterPorts) -> WriterEnd {
    let mut encoder = flight_log::foxglove::ImageEncoder::new(ports.options.jpeg_quality);
    let mut image_json = String::new();
    loop {
        // A stalled disk takes nothing off the queue until its token comes (a closed gate:
        // no more stalls).
        if let Some(gate) = &ports.gate {
            let _ = gate.recv();
        }
        let Ok(record) = ports.inbox.recv() else {
            break;
        };
        let result = match record {
            Record::Message { at, json } => {
                let r = write_out(&mut log, ports.options.live.as_ref(), at, json.as_bytes());
                let _ = ports.recycle.try_send(json);
                r
            }
            Record::Image {
                at,
                stamp_ns,
                rgb,
                size,
            } => {
                image_json.clear();
                let encoded = encoder.write_json(
                    &rgb,
                    size,
                    stamp_ns,
                    &ports.options.frame_id,
                    &mut image_json,
                );
                let _ = ports.recycle_images.try_send(rgb);
                match encoded {
                    Ok(()) => write_out(
                        &mut log,
                        ports.options.live.as_ref(),
                        at,
                        image_json.as_bytes(),
                    ),
                    // A frame that cannot be encoded is skipped, not the end of the log.
                    Err(e) => {
                        tracing::warn!("{e}");
                        Ok(())
                    }
                }
            }
            Record::Flush => log.flush(),
            Record::Metadata { name, entries } => log.write_metadata(&name, &entries),
        };
        if let Err(error) = result {
            return WriterEnd {
                log,
                error: Some(error),
            };
        }
    }
    WriterEnd { log, error: None }
}

/// Writes a rendered message into the log, and to the live view if there is one.
fn write_out(
    log: &mut LogWriter,
    live: Option<&LiveView>,
    at: Placement,
    json: &[u8],
) -> Result<(), LogError> {
    if let Some(live) = live {
        live.log(at.channel, json, at.log_time_ns);
    }
    log.write_json(
        at.channel,
        json,
        at.sequence,
        at.log_time_ns,
        at.publish_time_ns,
    )
}
