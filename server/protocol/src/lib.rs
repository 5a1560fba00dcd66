//! quadzen wire protocol (work in progress).
