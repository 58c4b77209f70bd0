"""ros.domains: a claimed domain id is held by no other claim on this machine."""
from __future__ import annotations

import subprocess
import sys

import pytest

from cml_maze_ros.ros.domains import claim_domain


def test_a_held_id_is_skipped_and_free_again_once_released():
    first = claim_domain(240, 242, start=0)
    second = claim_domain(240, 242, start=0)             # same start: the next free one
    assert (first.domain_id, second.domain_id) == (240, 241)
    first.release()
    assert claim_domain(240, 242, start=0).domain_id == 240
    second.release()


def test_another_process_does_not_get_an_id_held_here():
    held = [claim_domain(240, 241, start=0), claim_domain(240, 241, start=0)]
    code = ('from cml_maze_ros.ros.domains import claim_domain\n'
            'try:\n    claim_domain(240, 241, start=0)\nexcept RuntimeError as e:\n'
            '    print(e)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert 'every ROS domain id in 240..241 is held' in out.stdout, out.stderr
    with pytest.raises(RuntimeError, match='held by another run'):
        claim_domain(240, 241)
    for claim in held:
        claim.release()
