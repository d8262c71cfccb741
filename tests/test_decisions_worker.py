"""The assessment worker: a look runs off the caller's thread, and its result or error comes back."""

import time

import numpy as np
import pytest

from behaviours.viewpoint.assessment import ViewAssessment, ViewPolicy
from behaviours.viewpoint.assessment_worker import AssessmentWorker
from behaviours.viewpoint.shape_samples import DegenerateSamples
from tests.decision_streams import stream

# FastMCD on 500 samples: a real, slow look (30 ms on a quiet machine, seconds under load).
SLOW = ViewPolicy(rule="point", n_samples=500, covariance="mcd")


def wait(worker, timeout_s=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        done, result = worker.poll()
        if done:
            return result
        time.sleep(0.005)
    raise AssertionError("the worker did not finish")


def samples(n=500, seed=0):
    return stream(np.random.default_rng(seed), "iid", n), np.full(n, 0.3)


def test_submit_returns_while_a_slow_look_is_still_running():
    x, yaws = samples()
    with AssessmentWorker() as worker:
        worker.submit(SLOW, x, yaws)
        still_running = worker.busy  # submit came back before the look was done
        done, _ = worker.poll()
        result = wait(worker)
    assert still_running and not done
    assert isinstance(result, ViewAssessment) and result.n_samples == 500


def test_a_look_that_wants_more_samples_comes_back_as_none():
    x, yaws = samples(20)
    with AssessmentWorker() as worker:
        worker.submit(ViewPolicy(rule="point", n_samples=1000), x, yaws)
        assert wait(worker) is None


def test_an_error_in_the_look_comes_back_as_the_exception():
    with AssessmentWorker() as worker:
        worker.submit(ViewPolicy(rule="point", n_samples=50), np.tile([0.3, 0.2, 0.1], (50, 1)), np.zeros(50))
        assert isinstance(wait(worker), DegenerateSamples)


def test_a_cancelled_look_is_never_reported_and_the_next_one_is():
    x, yaws = samples()
    with AssessmentWorker() as worker:
        worker.submit(SLOW, x, yaws)
        worker.cancel()
        assert worker.poll() == (False, None)
        worker.submit(ViewPolicy(rule="point", n_samples=100), x[:100], yaws[:100])
        result = wait(worker)
    assert isinstance(result, ViewAssessment) and result.n_samples == 100


def test_a_second_submit_while_busy_is_refused():
    x, yaws = samples()
    with AssessmentWorker() as worker:
        worker.submit(SLOW, x, yaws)
        with pytest.raises(RuntimeError, match="still running"):
            worker.submit(SLOW, x, yaws)


def test_the_worker_computes_on_a_copy_of_the_samples():
    x, yaws = samples()
    with AssessmentWorker() as worker:
        worker.submit(SLOW, x, yaws)
        x[:] = 0.0  # the leaf keeps filling its buffer
        result = wait(worker)
    assert isinstance(result, ViewAssessment) and np.isfinite(result.criteria.d_optimality)
