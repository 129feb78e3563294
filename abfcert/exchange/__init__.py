"""Exchange with the verification ecosystem: ONNX in, ONNX and VNN-LIB out.

* :mod:`~abfcert.exchange.onnx_import` reads MLP barriers and controllers from ONNX files
  (with the ``onnx`` package only: a protobuf parse, never an evaluation) and fills a candidate
  template with them, weights widened to float64 exactly;
* :mod:`~abfcert.exchange.mlp_export` writes a candidate's networks back to ONNX;
* :mod:`~abfcert.exchange.vnnlib_export` writes, for the boundary cells a certificate left
  undecided, one ONNX graph computing ``(L_f B, B)`` and one VNN-LIB property per cell whose
  UNSAT answer certifies the cell, in the VNN-COMP benchmark layout.

Like the checker, nothing here imports torch, gymnasium, stable-baselines3 or the learner;
``onnx`` (the ``onnx`` extra) is imported only by the modules that need it, so importing this
package costs nothing.
"""
