//! Hardware-in-the-loop and process-level tests of tsloc; the tests live in `tests/`.
