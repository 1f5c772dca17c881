"""Which recorded keys a policy reads, chosen from what a dataset holds.

The paper's inputs are the default: both camera views and qpos (the arm joints and the
gripper's opening). The force channels (`force/tracking_error`, `force/tracking_factor`: see
`acef.record.observation`) join by default when every episode was recorded with feedback on,
since only then did the operator act on them. The follower's contact-force estimate
(`force/contact_estimate`, the signal the observer cue renders) is the "contact" group, asked
for explicitly (`contact=True`): the paper's policies did not read it, and datasets recorded
before it existed lack it, so keeping it out of "force" keeps their inputs as they were.
`privileged/object_pose` (simulator truth) is never a default. A chosen input the dataset
lacks is one message that names the key and the option that does without it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from acef.errors import InputError
from acef.record.schema import POLICY_INPUTS

# the `acef train` option that leaves each group out, or puts it in
WITHOUT = {"qpos": None, "cameras": "--no-cameras", "force": "--no-force",
           "contact": "without --contact", "privileged": "without --privileged"}


def check_keys(features: Mapping[str, Any], keys: tuple[str, ...],
               where: str = "the dataset") -> None:
    """`InputError` for the first of `keys` that `features` lacks, naming the way round it."""
    for key in keys:
        if key not in features:
            group = next((g for g, ks in POLICY_INPUTS.items() if key in ks), None)
            fix = WITHOUT.get(group) if group else None
            hint = (f"train without it ({fix})" if fix else
                    "record the dataset again with acef record" if group else
                    f"pick inputs the dataset has (`acef dataset info {where}` lists them)")
            raise InputError(f"{where} has no '{key}', which the "
                             f"{group or 'chosen'} input needs; {hint}")


@dataclass(frozen=True)
class Inputs:
    state_keys: tuple[str, ...]
    camera_keys: tuple[str, ...]
    groups: tuple[str, ...]


def choose_inputs(features: Mapping[str, Any], feedback_on: bool, *, cameras: bool = True,
                  force: bool | None = None, contact: bool = False,
                  privileged: bool = False, where: str = "the dataset") -> Inputs:
    """The groups to read (`force=None`: as `feedback_on`) and their keys, all present in
    `features` (else `InputError` naming the first missing key and the way round it)."""
    groups = ["qpos"]
    if cameras:
        groups.append("cameras")
    if force or (force is None and feedback_on):
        groups.append("force")
    if contact:
        groups.append("contact")
    if privileged:
        groups.append("privileged")
    check_keys(features, tuple(k for g in groups for k in POLICY_INPUTS[g]), where)
    state = tuple(k for g in groups if g != "cameras" for k in POLICY_INPUTS[g])
    cams = POLICY_INPUTS["cameras"] if cameras else ()
    return Inputs(state, cams, tuple(groups))
