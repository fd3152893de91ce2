"""The one base of every error in what a user gives (model file, scenario, task, log,
bag, command-line option).  Each subclass's message is one line naming the file and
the field (or line, column, option); ``ssmm`` prints it and exits with status 2.

It lives in the lowest layer (derive/) so that the derivation's ``ModelError`` and the
runtime's errors (ssmm.errors, ssmm.sim.errors, ssmm.data.errors, ssmm.mpc.task) share it
without an upward import."""


class InputError(ValueError):
    """Bad user input: one line naming the file and the field; exit status 2."""


class ModelError(InputError):
    """A problem in a model file; the message is one line naming the key (raised by
    derive/model.py's parser and by whatever reads a model's tables: the effects too)."""
