"""Procedure 1 end to end (:mod:`.pipeline`), the direct baseline's certificate (:mod:`.direct`),
and certificates: assembly with exact numbers, writing, and reading for use through the kernel
(:mod:`.certificate`, :func:`~verify.certify.certificate.load_checked`)."""
