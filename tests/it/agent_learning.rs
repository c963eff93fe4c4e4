//! The learning tests: the model must learn in short runs. They are the binary's longest tests
//! (tens of seconds each), and libtest starts tests in the order of their names, so their
//! module sorts first: they start at once on the two cores and the short tests fill in beside
//! them, instead of one of them starting last and running alone (CONTRIBUTING.md "CI time").

mod full_agent_learning;
mod tracking_learning;
mod vergence_learning;
