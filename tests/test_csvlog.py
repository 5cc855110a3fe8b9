"""The learners' CSV logs: header once, appended rows, resume cut back atomically."""

import csv

from mjx_posture.csvlog import CsvLog


def test_csv_log_appends_and_a_resume_keeps_only_the_covered_rows(tmp_path):
    path = tmp_path / "log.csv"
    log = CsvLog(path, ("step", "value")).start()
    log.append([dict(step=1, value=0.5), dict(step=2, value=0.25)])
    log.append([dict(step=3, value=0.125)])

    def rows():
        with path.open() as f:
            return [(int(r["step"]), float(r["value"])) for r in csv.DictReader(f)]

    assert rows() == [(1, 0.5), (2, 0.25), (3, 0.125)]
    CsvLog(path, ("step", "value")).start(resume=True)  # keeps everything
    assert rows() == [(1, 0.5), (2, 0.25), (3, 0.125)]
    # a killed run resumed from the checkpoint of step 2: step 3 is dropped, then redone
    log = CsvLog(path, ("step", "value")).start(resume=True, keep=lambda r: int(r["step"]) <= 2)
    log.append([dict(step=3, value=1.0)])
    assert rows() == [(1, 0.5), (2, 0.25), (3, 1.0)]
    assert not list(tmp_path.glob(".*.tmp"))
    CsvLog(path, ("step", "value")).start()  # a new run starts empty
    assert rows() == []
    CsvLog(tmp_path / "none.csv", ("step",)).start(resume=True)  # nothing to resume: a header
    assert (tmp_path / "none.csv").read_text().strip() == "step"
