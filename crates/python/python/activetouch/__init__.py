"""activetouch: biomimetic active touch with a Rust core.

The histogram likelihood model, Bayesian beliefs, simulated TacTip / iCub / roller datasets,
offline Monte Carlo validation and edge following of the activetouch toolkit, for numpy users:

>>> import activetouch as at
>>> train = at.simulate_dataset("icub-edge", "train", seed=1, angles=8, location_stride=4, repeats=2)
>>> model = at.HistogramModel.train(train["taps"], train["location_index"], train["identity_index"],
...                                 train["locations_mm"], train["identities_deg"])
>>> model.log_likelihood(train["taps"][0]).shape == (model.n_locations, model.n_identities)
True

Files are the CLI's: datasets are the `.npz` layout `activetouch simulate dataset` writes, models
the files of `activetouch train`. The Gymnasium environment `activetouch/EdgeFollow-v0` is
registered by `import activetouch.gym`.
"""

from activetouch._activetouch import (
    DEFAULT_EPSILON,
    DEFAULT_N_BINS,
    Belief,
    EdgeFollowSim,
    HistogramModel,
    __version__,
    default_edge_model,
    follow,
    load_dataset,
    save_dataset,
    simulate_dataset,
    validate,
)

__all__ = [
    "DEFAULT_EPSILON",
    "DEFAULT_N_BINS",
    "Belief",
    "EdgeFollowSim",
    "HistogramModel",
    "__version__",
    "default_edge_model",
    "follow",
    "load_dataset",
    "save_dataset",
    "simulate_dataset",
    "validate",
]
