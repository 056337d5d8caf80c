"""The exception hierarchy of etsearch.

Every error raised on purpose by etsearch derives from :class:`EtsearchError`, so a caller (the
CLI, a notebook, a sweep runner) can catch one type and print one readable line. Every class is
defined here and exported from :mod:`etsearch`; the modules that raise one import it from here.

Errors about values (a scenario field, an argument, a file's contents) also subclass
:class:`ValueError`, errors about the environment (a model, OpenGL, a job) :class:`RuntimeError`,
so code written against the builtins keeps catching them.

Builtin exceptions are left only for programmer errors deep inside the library (an array of the
wrong shape passed between two etsearch functions, a missing argument that the caller must always
give); no command-line input reaches one.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ArgumentError",
    "CacheError",
    "CacheWarning",
    "CheckpointError",
    "DenoiseError",
    "EtsearchError",
    "EtsearchWarning",
    "ExecutorError",
    "FileError",
    "ImageError",
    "Interrupted",
    "LensError",
    "LimitError",
    "ModelError",
    "PlotInputError",
    "PolicyError",
    "RecordingError",
    "RenderError",
    "ScenarioError",
    "SearchInterrupted",
    "SensorError",
    "UnreachableError",
    "ViewerError",
]


class EtsearchError(Exception):
    """Root of every exception that etsearch raises on purpose."""


class ScenarioError(EtsearchError, ValueError):
    """A scenario file or value is missing, malformed or out of range.

    Args:
        message: Full, one-line description: the field, the bad value and what is allowed.
        field: Dotted path of the offending field (``"energy.e_bound"``), or ``None`` when the
            problem is the file itself.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class UnreachableError(EtsearchError, ValueError):
    """No inverse-kinematics solution exists inside the joint limits for a requested pose."""


class ModelError(EtsearchError, RuntimeError):
    """A robot or scene model could not be found, composed or loaded."""


class RenderError(EtsearchError, RuntimeError):
    """Offscreen rendering is not available (no working OpenGL backend)."""


class ViewerError(EtsearchError, RuntimeError):
    """The Rerun web viewer of ``etsearch view`` exited at its start or did not answer."""


class ImageError(EtsearchError, ValueError):
    """An image cannot be read or used, or an image-analysis argument is bad.

    Raised for an unreadable image file, an unsupported shape or dtype, and an unknown noise
    estimator or channel; the message names the argument, the bad value and what is allowed.
    """


class ExecutorError(EtsearchError, RuntimeError):
    """A parallel job failed for good, or the executor could not run the jobs at all.

    Args:
        message: Full, one-line description: which job failed, after how many attempts, and why
            (or why the executor cannot start, and what to do about it).
        index: Position of the failed job in the job list, or ``None`` when no single job is to
            blame (Ray missing, a cluster that cannot be reached, a bad argument).
        job: The failed job as it was given, or ``None``.
        attempts: How many times the job was run, retries included; ``0`` when none ran.
    """

    def __init__(
        self,
        message: str,
        *,
        index: int | None = None,
        job: object = None,
        attempts: int = 0,
    ) -> None:
        super().__init__(message)
        self.index = index
        self.job = job
        self.attempts = attempts


class SensorError(EtsearchError, ValueError):
    """Bad sensor-model parameters, or a frame the sensor model cannot take."""


class LensError(EtsearchError, ValueError):
    """Bad lens parameters (:mod:`etsearch.vision.lens`), or a distortion too strong to invert.

    A distortion coefficient or intrinsic that is not a finite number or out of range, an unknown
    vignetting model, a vignetting gain outside (0, 1], or coefficients under which the distorted
    frame has no one-to-one map back to the pinhole render (the radial profile folds within the
    frame, or the inverse does not converge). The message names the field or the coefficients,
    the bad value and what is allowed.

    Args:
        message: Full, one-line description.
        field: The field at fault (``"k1"``, ``"model"``), or ``None`` when the coefficients are
            at fault together.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class ArgumentError(EtsearchError, ValueError):
    """A function or command argument is out of range or not one of the allowed choices.

    For values that come from a command line or a caller rather than from a scenario file (those
    are a :class:`ScenarioError`); the message names the argument, the bad value and what is
    allowed.
    """


class PolicyError(ArgumentError):
    """A policy cannot be found, loaded or built, or it broke the loop's rules.

    An unknown ``policy.name`` (the message lists the built-in and installed ones), a
    ``module:attribute`` that does not import, an object that is no policy, or a decision
    outside the explorable set (a move the budget or the return rule forbids). An
    :class:`ArgumentError`, so that callers that caught an unknown name as one still do.
    """


class CacheError(EtsearchError, ValueError):
    """A cached file (energy matrix, rendered truth map) cannot be used.

    Missing, unreadable, not a cache file, truncated, written for another key (a foreign file)
    or failing its checksum. The message names the file and what is wrong with it; the callers
    that fill a cache report it as a :class:`CacheWarning` and compute the data again.
    """


class FileError(EtsearchError, ValueError):
    """A file etsearch reads is not what it should be.

    Not a regular file (a FIFO, a device such as ``/dev/zero``, a folder), larger than the limit
    of its kind, or unreadable. Checked on the open file before anything is read, and read with
    a bound, so a FIFO never blocks and a device is never read to the end. The message names the
    file, what is wrong and the limit; readers of caches turn it into a
    :class:`CacheError` (a warning and a rebuild), readers of inputs into a one-line error.
    """


class LimitError(EtsearchError, ValueError):
    """An input asks for more work than a limit of :mod:`etsearch.limits` allows.

    The runs a sweep or a suite expands to, ``bench invariants --runs``, the loaded size of a
    noise field file. The message names the count, the limit and the environment variable that
    raises it.
    """


class Interrupted(BaseException):
    """Ctrl-C (SIGINT) or SIGTERM during a command, raised in the main thread by the CLI's handler.

    The one class here that is not an :class:`EtsearchError`: like :class:`KeyboardInterrupt` it
    is a :class:`BaseException`, so ``except Exception`` does not swallow it, but it is not a
    KeyboardInterrupt, so the CLI library does not turn it into a silent exit. The CLI prints
    one line and exits with code 128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM).

    Attributes:
        signum: The signal's number (``signal.SIGINT`` unless the handler says otherwise).
    """

    def __init__(self, *args: object, signum: int = 2) -> None:
        super().__init__(*args)
        self.signum = signum


class SearchInterrupted(Interrupted):
    """A search run was interrupted; ``result`` is its path so far (``stop_reason: interrupted``).

    Attributes:
        result: The :class:`~etsearch.search.result.SearchResult` up to the last measured node.
    """

    def __init__(self, result: Any, signum: int = 2) -> None:
        super().__init__(signum=signum)
        self.result = result


class CheckpointError(EtsearchError, ValueError):
    """A run's checkpoint cannot be resumed: missing, damaged, or of another scenario or world.

    The message names the file and what does not match.
    """


class EtsearchWarning(UserWarning):
    """Root of the warnings etsearch gives; the CLI prints each as one ``warning:`` line."""


class CacheWarning(EtsearchWarning):
    """A cache file was refused (corrupt, truncated, foreign) and its data is computed again."""


class DenoiseError(EtsearchError, ValueError):
    """A bad argument of the denoising comparison (:mod:`etsearch.vision.denoise`).

    A missing or unreadable image, an SNR out of range, or an unusable frame count or filter
    width.

    Args:
        message: Full, one-line description naming the argument, the value and what is allowed.
        argument: The argument at fault as the CLI spells it (``"IMAGE"``, ``"--snr-db"``).
    """

    def __init__(self, message: str, *, argument: str | None = None) -> None:
        super().__init__(message)
        self.argument = argument


class PlotInputError(EtsearchError, ValueError):
    """A file given to plot is missing, not JSON, or not a ``result.json`` or sweep output."""


class RecordingError(EtsearchError, ValueError):
    """A recording cannot be written where it was asked for (bad suffix, missing folder).

    Also raised for recording options out of range (frame rate, image width, JPEG quality).
    """
