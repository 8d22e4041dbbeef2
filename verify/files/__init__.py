"""Files: the strict JSON reader used for every input outside the kernel (:mod:`.jsonio`) and
output paths checked before any work starts, written atomically (:mod:`.outpaths`)."""
