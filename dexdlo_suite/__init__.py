"""dexdlo_suite: the DexDLO tasks as a dm_control composer suite."""

__version__ = '0.1.0'
