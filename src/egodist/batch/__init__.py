"""Whole corpora: the per-input work of a batch (``work``), its resumable journal (``journal``),
the local process pool (``pool``) and Ray (``distributed``); outputs identical to a serial run."""
