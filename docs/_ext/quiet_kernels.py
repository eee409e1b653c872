"""Sphinx extension: the notebooks' kernels get CurveZMQ keys, so their traffic is encrypted.

ipykernel (7 and later) warns in every kernel started over TCP without CurveZMQ keys that the
traffic is unencrypted -- one ``[IPKernelApp] WARNING`` line per executed notebook, dozens in a
``make docs`` (issue 27, L11).  jupyter_client can provision the keys itself
(``KernelManager.transport_encryption``: ``"auto"`` provisions them where the kernelspec declares
``curve`` support, as ipykernel's does, and keeps plain TCP for a kernel that does not), but its
default is ``"disabled"``, and myst-nb / jupyter-cache create their kernel managers with no
configuration; so the default of that trait is what this changes.  Without CurveZMQ in pyzmq
nothing changes.
"""

from __future__ import annotations


def encrypt_kernels() -> bool:
    """Make ``"auto"`` the default ``transport_encryption`` of every kernel manager created
    later; False (and nothing changed) where pyzmq was built without CurveZMQ."""
    import zmq
    from jupyter_client.manager import KernelManager

    if not zmq.has("curve"):
        return False
    KernelManager.class_traits()["transport_encryption"].default_value = "auto"
    return True


def setup(app):
    encrypt_kernels()
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
