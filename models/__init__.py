"""Robot models shipped with ocra_drake: its package data ``ocra_drake.data.models``."""
