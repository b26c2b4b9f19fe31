# Init conjunctions and gr1c's left-associative -> and <->: a -> b -> c is (a -> b) -> c.
ENV: a b;
SYS: c d;
ENVINIT: a & !b;
SYSINIT: c & !d | d;
ENVTRANS: [](a' -> b' -> a);
SYSTRANS: [](c' <-> d' <-> a') & [](d' -> !c');
SYSGOAL: []<>(c) & []<>(d);
ENVGOAL: []<>(a) & []<>(!a);
