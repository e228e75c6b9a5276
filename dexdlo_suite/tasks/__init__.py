"""The five DexDLO tasks; `dexdlo_suite.suite` registers them by name."""
