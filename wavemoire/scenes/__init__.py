"""Scene files shipped with wavemoire (``default.toml``: the scene ``wavemoire render`` runs without a file)."""
