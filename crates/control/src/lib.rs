//! Active-touch policies (fixation, edge servoing, trajectory) and the perceive-act loop.
