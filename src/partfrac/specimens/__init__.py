"""Ready-made specimens of the paper (composition: may import anything but config/cli)."""

from partfrac.specimens.tension import Specimen, direct_tension

__all__ = ["Specimen", "direct_tension"]
