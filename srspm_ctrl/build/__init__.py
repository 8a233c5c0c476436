"""Compiled code: C generation, the compiler and the disk cache (:mod:`.codegen`); standalone C (:mod:`.export`)."""
