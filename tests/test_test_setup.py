"""The test suite's own set-up: what lets `make test` run its files in parallel safely."""

import re
from pathlib import Path

from conftest import DDS_TEST_FILES

TESTS = Path(__file__).parent
# what opens a DDS participant (directly, through the CLI, or in a probe subprocess)
OPENS_DDS = re.compile(
    r'Ros2Node\(|SimRos2\(|DomainParticipant\(|Ros2CommandLink\(|ros2_netns_probe|"--ros2"'
)


def test_every_file_that_opens_dds_runs_in_the_one_dds_group():
    files = [p for p in TESTS.glob("test_*.py") if p.name != Path(__file__).name]
    opening = {p.name for p in files if OPENS_DDS.search(p.read_text())}
    assert opening, "the pattern finds none: it no longer matches how the tests open DDS"
    assert opening <= DDS_TEST_FILES, (
        f"add to conftest.DDS_TEST_FILES: {sorted(opening - DDS_TEST_FILES)}"
    )
    assert {p.name for p in files} >= DDS_TEST_FILES, "a listed file is gone"
