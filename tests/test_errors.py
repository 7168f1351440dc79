import pickle

from posetriplet.errors import InputError


def test_an_input_error_survives_pickling_from_a_worker_process():
    error = pickle.loads(pickle.dumps(InputError("clip.npz", "no joints_2d")))
    assert isinstance(error, InputError) and str(error) == "clip.npz: no joints_2d"
    assert (error.source, error.problem) == ("clip.npz", "no joints_2d")
