"""The version of partfrac (``partfrac.__version__``), written into the files a run leaves
(``history.h5``, checkpoints, ``run.json``). Imports nothing: any module may import it."""

__version__ = "0.1.0"
