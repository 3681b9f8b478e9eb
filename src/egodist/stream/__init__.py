"""Streams: frames in, tracked and smoothed per-person distances out (``egodist run``)."""
