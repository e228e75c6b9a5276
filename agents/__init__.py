"""Binaries: train, evaluate and plot DexDLO policies (absl flags)."""
