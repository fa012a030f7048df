"""Task sets shipped with ocra_drake, installed as its package data ``ocra_drake.data.tasksets``."""
