"""The environment reference, ``docs/reference.md``, printed from the definitions.

The page is the env's class docstring (Gymnasium's convention: Description, Action Space,
Observation Space, Rewards, Starting State, Info, Episode End, Arguments), whose action and
argument tables come from :data:`rcforce_gym.actions.ACTION_MAPPINGS` and
:data:`rcforce_gym.arguments.ARGUMENTS`, after the registered presets. A test holds the file to
this function, so the page cannot drift from the code::

    python -m rcforce_gym.reference > docs/reference.md
"""

from __future__ import annotations

import inspect
import re

from .arguments import GROUPS
from .env import ContactForceEnv
from .presets import presets_table
from .random_policy import random_policy_table

TITLE = "# ContactForce-v0 reference"
NOTE = (
    "Printed by `python -m rcforce_gym.reference` from the definitions in the code (the env's "
    "docstring, `rcforce_gym.arguments`, `rcforce_gym.actions`, `rcforce_gym.presets`); edit those, "
    "not this page. `help(rcforce_gym.ContactForceEnv)` shows the same text."
)


#: what the random-policy table under the presets is (``rcforce_gym.random_policy``)
RANDOM_POLICY = (
    "What a uniformly random policy does on each preset (`rcforce_gym.random_policy`, measured again by "
    "`python -m rcforce_gym.random_policy`): of 20 episodes (env i seeded i, `action_space.sample()` seeded 0 at "
    "every step), how many run to the nominal end, and the median time at which the others were terminated, as "
    "registered and on the rated arm (`rcforce_gym.actuator.RATED_ARM` over the id's arguments).  The learner "
    "presets' v0 end every episode on the rated arm at its rated speed; their v1 (`rated_authority`, Version "
    "History) survive there.  The paper's, the anchor's and the anchored ids are not made for random actions.\n\n"
)


def markdown() -> str:
    """The reference page, in Markdown."""
    doc = inspect.cleandoc(ContactForceEnv.__doc__)
    summary, _, body = doc.partition("\n\n")
    body = body.replace("``", "`")
    groups = "\n".join(f"- **{name}**: {what}" for name, what in GROUPS.items())
    body = re.sub(r"^## Arguments\n", f"## Arguments\n\nThe groups:\n\n{groups}\n", body, flags=re.MULTILINE)
    presets = (
        "## Registered ids\n\n"
        "`import rcforce_gym` registers `ContactForce-v0` and one preset per interface that a policy of "
        "this project acts through; `gymnasium.make(ID, **overrides)` takes any argument below on top.\n\n"
        + presets_table()
        + "\n\n"
        + RANDOM_POLICY
        + random_policy_table()
    )
    return "\n\n".join([TITLE, NOTE, f"{summary}", presets, body]).rstrip() + "\n"


if __name__ == "__main__":
    print(markdown(), end="")
