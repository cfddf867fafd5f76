//! Case studies A–D (and any user sector) as data files, parsed and validated into `airspace` types. Not built yet.
