"""How a segment of the run executes, apart from what a step computes (``sim``): the step replayed from a trace
(:mod:`.traced`), the segment compiled into a package on disk (:mod:`.packaged`, named by content,
:mod:`.fingerprint`; run from its shared library, :mod:`.unpacked`; in cache-sized batch slices, :mod:`.slices`),
and the choice between them (:mod:`.autocompile`). Only this subpackage imports torch's compilers and private
modules; the eager step it is checked against is :class:`~drcc_torch.sim.stepper.Stepper`'s."""
