"""Reference methods, each registered in the entry-point group `shelftote.methods` (see eval/methods.py)."""
