"""partfrac: the random particle model of fracture (Bažant, Tabbara, Kazemi & Pijaudier-Cabot 1990).

Units throughout: mm, N, MPa (N/mm²), N/mm for fracture energy. Importing the package is
cheap: numpy only; scipy, matplotlib and the rest are imported where they are used.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
