"""Binaries (absl flags): train, evaluate, plot, render and benchmark."""
