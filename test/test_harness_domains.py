"""The harness's ROS domains: a fresh one per test, never one shared by two xdist workers."""

import ros_harness


def _sequence(monkeypatch, worker, count, base='150', tests=300):
    monkeypatch.setenv('DOB_TEST_DOMAIN_ID', base)
    if worker is None:
        monkeypatch.delenv('PYTEST_XDIST_WORKER', raising=False)
        monkeypatch.delenv('PYTEST_XDIST_WORKER_COUNT', raising=False)
    else:
        monkeypatch.setenv('PYTEST_XDIST_WORKER', f'gw{worker}')
        monkeypatch.setenv('PYTEST_XDIST_WORKER_COUNT', str(count))
    monkeypatch.setattr(ros_harness, '_DOMAIN', None)
    return [ros_harness.next_domain() for _ in range(tests)]


def test_without_xdist_each_test_moves_to_the_next_domain(monkeypatch):
    seq = _sequence(monkeypatch, None, 1, tests=60)
    assert seq[:3] == [151, 152, 153] and seq[49:52] == [200, 1, 2]


def test_two_workers_never_share_a_domain(monkeypatch):
    a = _sequence(monkeypatch, 0, 2)
    b = _sequence(monkeypatch, 1, 2)
    assert all(1 <= d <= 200 for d in a + b)
    assert set(a).isdisjoint(b)
    assert len(set(a[:100])) == 100             # fresh for 100 tests in a row


def test_spare_domains_stay_in_the_workers_range(monkeypatch):
    for worker in (0, 1):
        _sequence(monkeypatch, worker, 2, tests=1)
        for _ in range(150):
            ros_harness.next_domain()
            base = ros_harness.spare_domains(2)
            lo = 100 * worker
            assert lo < base and base + 1 <= lo + 100 and ros_harness.domain_id() not in \
                (base, base + 1)


def test_a_run_without_a_base_shares_one_across_its_workers(monkeypatch):
    monkeypatch.delenv('DOB_TEST_DOMAIN_ID', raising=False)
    monkeypatch.setenv('PYTEST_XDIST_TESTRUNUID', 'a3f0c2')
    firsts = []
    for worker in (0, 1):
        monkeypatch.setenv('PYTEST_XDIST_WORKER', f'gw{worker}')
        monkeypatch.setenv('PYTEST_XDIST_WORKER_COUNT', '2')
        monkeypatch.setattr(ros_harness, '_DOMAIN', None)
        firsts.append(ros_harness.domain_id())
    assert firsts[1] == firsts[0] + 100         # the same place in each worker's range
