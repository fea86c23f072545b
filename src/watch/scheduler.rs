//! The watcher's scheduling policy as data: which ready capture waits, which runs next, what
//! a changed or withdrawn capture does to the queue, and how far a stop request has gone. The
//! loop in `runtime::watch` only carries these decisions out, so each rule has a unit test.

use std::collections::{BTreeMap, VecDeque};

use super::inbox::Capture;
use super::ledger::{Identity, Ledger, Outcome, Verdict};

/// A capture waiting for a worker.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Queued {
    pub capture: Capture,
    pub identity: Identity,
}

/// A capture handed to a worker.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Job {
    pub capture: Capture,
    pub identity: Identity,
    /// The run number the ledger gives it.
    pub run: u32,
}

/// What offering a ready capture did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Offered {
    /// It joined the queue; `waiting` captures are queued now, this one included.
    Queued { verdict: Verdict, waiting: usize },
    /// It was queued already: its entry now holds these files.
    Updated,
    /// It is running with these very files.
    Running,
    /// These files were processed before; nothing to do.
    Skipped { run: u32, outcome: Outcome },
}

/// The queue and the running jobs.
#[derive(Debug)]
pub struct Scheduler {
    slots: usize,
    queue: VecDeque<Queued>,
    running: BTreeMap<String, Identity>,
}

impl Scheduler {
    /// A scheduler running at most `slots` captures at once (at least one).
    #[must_use]
    pub fn new(slots: usize) -> Self {
        Self {
            slots: slots.max(1),
            queue: VecDeque::new(),
            running: BTreeMap::new(),
        }
    }

    /// A capture whose files are complete, identified: queue it unless the ledger or the
    /// running jobs say it is dealt with. A capture already queued is never queued twice.
    pub fn offer(&mut self, capture: Capture, identity: Identity, ledger: &Ledger) -> Offered {
        if self.running.get(&capture.name) == Some(&identity) {
            return Offered::Running;
        }
        if let Some(q) = self
            .queue
            .iter_mut()
            .find(|q| q.capture.name == capture.name)
        {
            q.capture = capture;
            q.identity = identity;
            return Offered::Updated;
        }
        let verdict = ledger.verdict(&capture.name, &identity);
        if let Verdict::Already { run, outcome } = verdict {
            return Offered::Skipped { run, outcome };
        }
        self.queue.push_back(Queued { capture, identity });
        Offered::Queued {
            verdict,
            waiting: self.queue.len(),
        }
    }

    /// Takes `name` out of the queue (a file changed or left before its turn); whether it was
    /// queued. A running job is not touched: its result is recorded against the files it read.
    pub fn withdraw(&mut self, name: &str) -> bool {
        let before = self.queue.len();
        self.queue.retain(|q| q.capture.name != name);
        self.queue.len() != before
    }

    /// The next job to start, if a slot is free: the oldest queued capture that is not
    /// running already (a changed capture waits for its running run to end).
    pub fn next(&mut self, ledger: &Ledger) -> Option<Job> {
        if self.running.len() >= self.slots {
            return None;
        }
        let i = self
            .queue
            .iter()
            .position(|q| !self.running.contains_key(&q.capture.name))?;
        let q = self.queue.remove(i)?;
        self.running
            .insert(q.capture.name.clone(), q.identity.clone());
        Some(Job {
            run: ledger.next_run(&q.capture.name),
            capture: q.capture,
            identity: q.identity,
        })
    }

    /// A job ended (whatever its outcome): its slot is free.
    pub fn finished(&mut self, name: &str) {
        self.running.remove(name);
    }

    /// Captures waiting, in order.
    #[must_use]
    pub fn queued(&self) -> Vec<String> {
        self.queue.iter().map(|q| q.capture.name.clone()).collect()
    }

    /// Captures running, by name.
    #[must_use]
    pub fn running(&self) -> Vec<String> {
        self.running.keys().cloned().collect()
    }

    #[must_use]
    pub fn is_running(&self) -> bool {
        !self.running.is_empty()
    }
}

/// How far a request to stop has gone; each level includes the ones before it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub enum StopLevel {
    /// No stop asked for.
    #[default]
    Watching,
    /// Take no new job; let the running ones finish, then return.
    Finishing,
    /// Abandon the running jobs at their next progress step (nothing half-written is left;
    /// they run again at the next start), then return.
    Abandoning,
    /// Leave at once.
    Exiting,
}

impl StopLevel {
    /// Where a signal (SIGINT, SIGTERM) takes a watcher at this level: the first one stops it
    /// within the running job's next progress step, the next one leaves at once.
    #[must_use]
    pub fn after_signal(self) -> Self {
        match self {
            Self::Watching | Self::Finishing => Self::Abandoning,
            Self::Abandoning | Self::Exiting => Self::Exiting,
        }
    }

    /// The level as stored in an atomic.
    #[must_use]
    pub fn as_u8(self) -> u8 {
        self as u8
    }

    /// The level an atomic holds (anything past the last is [`Self::Exiting`]).
    #[must_use]
    pub fn from_u8(v: u8) -> Self {
        match v {
            0 => Self::Watching,
            1 => Self::Finishing,
            2 => Self::Abandoning,
            _ => Self::Exiting,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;
    use std::time::{Duration, SystemTime};

    use super::*;
    use crate::watch::inbox::Stat;
    use crate::watch::ledger::{FileIdentity, Run};

    fn stat(size: u64) -> Stat {
        Stat {
            size,
            mtime: SystemTime::UNIX_EPOCH + Duration::from_secs(size),
        }
    }

    fn capture(name: &str, size: u64) -> (Capture, Identity) {
        let file = |ext: &str| FileIdentity {
            file: format!("{name}.{ext}"),
            size,
            mtime_ns: size,
            head_blake3: format!("{size:064x}"),
        };
        (
            Capture {
                name: name.into(),
                video: PathBuf::from(format!("{name}.mp4")),
                scan: PathBuf::from(format!("{name}.jpg")),
                video_stat: stat(size),
                scan_stat: stat(size),
            },
            Identity {
                video: file("mp4"),
                scan: file("jpg"),
            },
        )
    }

    fn offer(s: &mut Scheduler, l: &Ledger, name: &str, size: u64) -> Offered {
        let (c, id) = capture(name, size);
        s.offer(c, id, l)
    }

    fn done(l: &mut Ledger, name: &str, size: u64) {
        let run = l.next_run(name);
        l.runs.push(Run {
            capture: name.into(),
            run,
            identity: capture(name, size).1,
            outcome: Outcome::Done,
            session: None,
            elements: None,
            error: None,
            started: 0,
            finished: 0,
            secs: 0.0,
        });
    }

    fn started(s: &mut Scheduler, l: &Ledger) -> Vec<String> {
        std::iter::from_fn(|| s.next(l))
            .map(|j| j.capture.name)
            .collect()
    }

    #[test]
    fn ready_captures_run_in_arrival_order_as_slots_free() {
        let (mut s, l) = (Scheduler::new(2), Ledger::default());
        for n in ["c", "a", "b"] {
            assert!(matches!(
                offer(&mut s, &l, n, 1),
                Offered::Queued {
                    verdict: Verdict::New,
                    ..
                }
            ));
        }
        assert_eq!(started(&mut s, &l), ["c", "a"], "two slots");
        assert_eq!(s.queued(), ["b"]);
        s.finished("a");
        assert_eq!(started(&mut s, &l), ["b"]);
        assert_eq!(s.running(), ["b", "c"]);
    }

    #[test]
    fn a_capture_offered_again_is_never_queued_twice() {
        let (mut s, l) = (Scheduler::new(1), Ledger::default());
        assert!(matches!(
            offer(&mut s, &l, "a", 1),
            Offered::Queued { waiting: 1, .. }
        ));
        // Seen again with new files before its turn: the one entry takes the new files.
        assert_eq!(offer(&mut s, &l, "a", 2), Offered::Updated);
        let job = s.next(&l).unwrap();
        assert_eq!(job.identity.video.size, 2);
        assert!(s.next(&l).is_none());
        // Seen again while running with the same files: nothing to do.
        assert_eq!(offer(&mut s, &l, "a", 2), Offered::Running);
        assert!(s.queued().is_empty());
    }

    #[test]
    fn processed_files_are_skipped_and_changed_ones_are_a_new_run() {
        let (mut s, mut l) = (Scheduler::new(1), Ledger::default());
        done(&mut l, "a", 1);
        assert_eq!(
            offer(&mut s, &l, "a", 1),
            Offered::Skipped {
                run: 1,
                outcome: Outcome::Done
            }
        );
        assert!(matches!(
            offer(&mut s, &l, "a", 2),
            Offered::Queued {
                verdict: Verdict::Changed { previous: 1 },
                ..
            }
        ));
        assert_eq!(s.next(&l).unwrap().run, 2);
    }

    #[test]
    fn a_changed_capture_waits_for_its_running_run_to_end() {
        let (mut s, l) = (Scheduler::new(2), Ledger::default());
        offer(&mut s, &l, "a", 1);
        assert_eq!(started(&mut s, &l), ["a"]);
        // Its file changes while it runs: queued, but not started beside itself.
        assert!(matches!(offer(&mut s, &l, "a", 2), Offered::Queued { .. }));
        offer(&mut s, &l, "b", 1);
        assert_eq!(started(&mut s, &l), ["b"], "b overtakes the waiting a");
        s.finished("a");
        let again = s.next(&l).unwrap();
        assert_eq!(
            (again.capture.name.as_str(), again.identity.video.size),
            ("a", 2)
        );
    }

    #[test]
    fn a_withdrawn_capture_leaves_the_queue_but_not_the_running_jobs() {
        let (mut s, l) = (Scheduler::new(1), Ledger::default());
        offer(&mut s, &l, "a", 1);
        offer(&mut s, &l, "b", 1);
        assert_eq!(started(&mut s, &l), ["a"]);
        assert!(s.withdraw("b"));
        assert!(!s.withdraw("b"), "only once");
        assert!(!s.withdraw("a"), "running, not queued");
        assert_eq!(s.running(), ["a"]);
        s.finished("a");
        assert!(s.next(&l).is_none());
        assert!(!s.is_running());
    }

    #[test]
    fn the_first_signal_abandons_and_the_second_exits() {
        use StopLevel::{Abandoning, Exiting, Finishing, Watching};
        assert_eq!(Watching.after_signal(), Abandoning);
        assert_eq!(Finishing.after_signal(), Abandoning);
        assert_eq!(Abandoning.after_signal(), Exiting);
        assert_eq!(Exiting.after_signal(), Exiting);
        for l in [Watching, Finishing, Abandoning, Exiting] {
            assert_eq!(StopLevel::from_u8(l.as_u8()), l);
        }
        assert!(Watching < Finishing && Finishing < Abandoning && Abandoning < Exiting);
    }
}
