"""The application layer above the library: the command line (``wavemoire render | sweep | optimize | demo``), its
jobs (what each command computes and writes), scene files (TOML) and the atomic writers. Nothing in the library
imports from here."""
