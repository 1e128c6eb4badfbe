"""Published values of the four seed papers, one module per paper, each with citations.

Comparison targets for the reproductions and the tests -- never output. Cleaned-up numbers
from shared/reference/published-values.md; magnitudes as printed, signs (where given) in
twipkit's conventions. The seed texts are in shared/seeds/. Import the paper's module, e.g.
``from twipkit.studies.published import seed001``; seed 000's names are also re-exported here.
"""

from twipkit.studies.published.seed000 import *  # noqa: F403
from twipkit.studies.published.seed000 import __all__ as _seed000

__all__ = [*_seed000]
