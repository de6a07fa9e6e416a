import pytest

import rackfeeder as rf


@pytest.fixture
def p() -> rf.Params:
    return rf.Params.lab_rig()
