"""Trackers learned here: pair sampling, training loops and ONNX export (``usvdash train``).

torch is imported only inside this package, and only by the modules that train or export
(``siamfc``, ``train``, ``export``); the pair sampler, the data-source specs, the model cards and
the registry of trainable models stay torch-free, so listing and testing them needs no torch.
Install the extra with ``pip install 'usvdash[train]'``.
"""

TORCH_HINT = "pip install 'usvdash[train]'"
"""What to run when torch is missing."""
