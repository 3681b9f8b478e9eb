"""Whole corpora, driven by a list of inputs and typed settings (``settings``), never by command-line
flags: image batches (``images.run_image_batch``), batches of recorded sources
(``source_batch.run_source_batch``, each source run by ``one_source``); the per-input work of an image
batch (``work``), its resumable journal (``journal``, ``sources``), the local process pool (``pool``)
and Ray (``distributed``); outputs identical to a serial run."""
