"""OP-ELM: random kernel pool + MRSR selection + least squares, and the SLFN it produces.

    from elm_footstep.opelm import OPELM, save_model, load_model
    est = OPELM(n_kernels=1000, n_sigmoid=30000, random_state=0).fit(X, Y)
    save_model(est.model_, "policy.xml"); model = load_model("policy.slfn")
"""
from .estimator import OPELM, kernel_bytes
from .modelfile import ModelFileError, load_model, save_model
from .mrsr import MRSRResult, mrsr
from .pool import KernelSet, sample_pool
from .slfn import SLFN, average_models

__all__ = ["OPELM", "SLFN", "KernelSet", "average_models", "MRSRResult", "ModelFileError", "kernel_bytes", "load_model",
           "mrsr", "sample_pool", "save_model"]
