//! Where [`crate::reproduce_with_progress`] has got, for a progress display: the paper and the
//! figure (or stage) its runner is on. Runners mark their stages with [`stage`]; outside a
//! reproduction, or when nobody observes it, a stage costs a thread-local lookup.

use std::cell::RefCell;
use std::sync::Arc;

/// One step of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReproduceProgress<'a> {
    /// The paper being run (1-based) of `papers`.
    pub paper: usize,
    pub papers: usize,
    pub paper_name: &'a str,
    /// What its runner said it is doing (`None` as the paper starts and once it is done).
    pub stage: Option<&'a str>,
    /// Papers finished, this one included once it is done.
    pub papers_done: usize,
}

/// Receives every step; called on the thread that runs the reproduction.
pub type Observer = dyn Fn(&ReproduceProgress<'_>) + Send + Sync;

struct Current {
    observer: Arc<Observer>,
    paper: usize,
    papers: usize,
    paper_name: String,
    papers_done: usize,
}

thread_local! {
    static CURRENT: RefCell<Option<Current>> = const { RefCell::new(None) };
}

/// Tells the observer of the running reproduction (if any) that its runner is now at `what`
/// (e.g. "Fig. 7: active vs passive", "Fig. 11: gain 3 of 5").
pub(crate) fn stage(what: &str) {
    CURRENT.with(|current| {
        if let Some(c) = &*current.borrow() {
            (c.observer)(&ReproduceProgress {
                paper: c.paper,
                papers: c.papers,
                paper_name: &c.paper_name,
                stage: Some(what),
                papers_done: c.papers_done,
            });
        }
    });
}

/// Observes the papers run on this thread until dropped.
pub(crate) struct Observing;

impl Observing {
    pub(crate) fn start(observer: Arc<Observer>, papers: usize) -> Self {
        CURRENT.with(|current| {
            *current.borrow_mut() = Some(Current {
                observer,
                paper: 0,
                papers,
                paper_name: String::new(),
                papers_done: 0,
            })
        });
        Observing
    }

    /// Paper `paper` (1-based) starts.
    pub(crate) fn paper(&self, paper: usize, name: &str) {
        self.update(|c| {
            c.paper = paper;
            c.paper_name = name.to_string();
        });
    }

    /// The current paper is done.
    pub(crate) fn paper_done(&self) {
        self.update(|c| c.papers_done += 1);
    }

    fn update(&self, change: impl FnOnce(&mut Current)) {
        CURRENT.with(|current| {
            let observer = {
                let mut current = current.borrow_mut();
                let Some(c) = current.as_mut() else { return };
                change(c);
                Arc::clone(&c.observer)
            };
            let current = current.borrow();
            if let Some(c) = &*current {
                observer(&ReproduceProgress {
                    paper: c.paper,
                    papers: c.papers,
                    paper_name: &c.paper_name,
                    stage: None,
                    papers_done: c.papers_done,
                });
            }
        });
    }
}

impl Drop for Observing {
    fn drop(&mut self) {
        CURRENT.with(|current| *current.borrow_mut() = None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn stages_reach_the_observer_only_while_observing() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        stage("before: nobody observes");
        {
            let log = Arc::clone(&seen);
            let observing = Observing::start(
                Arc::new(move |p: &ReproduceProgress<'_>| {
                    log.lock().unwrap().push(format!(
                        "{}/{} {} {:?} done {}",
                        p.paper, p.papers, p.paper_name, p.stage, p.papers_done
                    ))
                }),
                2,
            );
            observing.paper(1, "first");
            stage("Fig. 6");
            observing.paper_done();
            observing.paper(2, "second");
        }
        stage("after: nobody observes");
        assert_eq!(
            *seen.lock().unwrap(),
            [
                "1/2 first None done 0",
                "1/2 first Some(\"Fig. 6\") done 0",
                "1/2 first None done 1",
                "2/2 second None done 1",
            ]
        );
    }
}
