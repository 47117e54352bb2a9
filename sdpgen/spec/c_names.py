"""Identifiers the C standard library declares or reserves (C99/C11 clause 7), as data.

A model name prefixes every C symbol and a signal name becomes a C
parameter; either must not be a name the standard headers declare (a macro
such as ``INFINITY`` or ``EOF`` would be expanded in the generated code,
``Python.h`` of the cffi module pulls in <stdio.h> and <errno.h> too), nor
one the standard reserves for future use (7.26, "future library directions").

:data:`HEADER_NAMES` maps each header to the identifiers it declares: macros,
functions, types and tags; :data:`RESERVED_PATTERNS` holds the 7.26 patterns
and the common extensions (``M_PI`` ...). :func:`reserved_by` says which
header or rule reserves a name.
"""

from __future__ import annotations

import re

__all__ = ["HEADER_NAMES", "RESERVED_PATTERNS", "reserved_by"]


def _with_fl(names: str) -> str:
    """Each math function with its float (f) and long double (l) forms."""
    return " ".join(f"{name} {name}f {name}l" for name in names.split())


_MATH_FUNCTIONS = _with_fl(
    """acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp ilogb
    ldexp log log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma
    ceil floor nearbyint rint lrint llrint round lround llround trunc fmod remainder remquo copysign nan
    nextafter nexttoward fdim fmax fmin fma"""
)
_COMPLEX_FUNCTIONS = _with_fl(
    """cabs cacos cacosh carg casin casinh catan catanh ccos ccosh cexp cimag clog conj cpow cproj creal
    csin csinh csqrt ctan ctanh"""
)
_FLOAT_LIMITS = " ".join(
    f"{prefix}_{what}"
    for prefix in ("FLT", "DBL", "LDBL")
    for what in "MANT_DIG DIG MIN_EXP MIN_10_EXP MAX_EXP MAX_10_EXP MAX EPSILON MIN TRUE_MIN DECIMAL_DIG HAS_SUBNORM".split()
)

HEADER_NAMES: dict[str, frozenset[str]] = {
    header: frozenset(names.split())
    for header, names in {
        "assert.h": "assert NDEBUG static_assert",
        "complex.h": "complex _Complex_I imaginary _Imaginary_I I CMPLX CMPLXF CMPLXL " + _COMPLEX_FUNCTIONS,
        "ctype.h": "isalnum isalpha isblank iscntrl isdigit isgraph islower isprint ispunct isspace isupper isxdigit tolower toupper",
        "errno.h": "errno EDOM EILSEQ ERANGE",
        "fenv.h": """fenv_t fexcept_t feclearexcept fegetexceptflag feraiseexcept fesetexceptflag fetestexcept
            fegetround fesetround fegetenv feholdexcept fesetenv feupdateenv FE_DFL_ENV FE_DIVBYZERO FE_INEXACT
            FE_INVALID FE_OVERFLOW FE_UNDERFLOW FE_ALL_EXCEPT FE_DOWNWARD FE_TONEAREST FE_TOWARDZERO FE_UPWARD""",
        "float.h": "FLT_ROUNDS FLT_EVAL_METHOD FLT_RADIX DECIMAL_DIG " + _FLOAT_LIMITS,
        "inttypes.h": "imaxdiv_t imaxabs imaxdiv strtoimax strtoumax wcstoimax wcstoumax",
        "iso646.h": "and and_eq bitand bitor compl not not_eq or or_eq xor xor_eq",
        "limits.h": """CHAR_BIT SCHAR_MIN SCHAR_MAX UCHAR_MAX CHAR_MIN CHAR_MAX MB_LEN_MAX SHRT_MIN SHRT_MAX USHRT_MAX
            INT_MIN INT_MAX UINT_MAX LONG_MIN LONG_MAX ULONG_MAX LLONG_MIN LLONG_MAX ULLONG_MAX""",
        "locale.h": "lconv setlocale localeconv NULL LC_ALL LC_COLLATE LC_CTYPE LC_MONETARY LC_NUMERIC LC_TIME",
        "math.h": """float_t double_t HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL
            FP_SUBNORMAL FP_ZERO FP_FAST_FMA FP_FAST_FMAF FP_FAST_FMAL FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO
            MATH_ERREXCEPT math_errhandling fpclassify isfinite isinf isnan isnormal signbit isgreater
            isgreaterequal isless islessequal islessgreater isunordered """ + _MATH_FUNCTIONS,
        "setjmp.h": "jmp_buf setjmp longjmp",
        "signal.h": "sig_atomic_t SIG_DFL SIG_ERR SIG_IGN SIGABRT SIGFPE SIGILL SIGINT SIGSEGV SIGTERM signal raise",
        "stdalign.h": "alignas alignof __alignas_is_defined",
        "stdarg.h": "va_list va_start va_arg va_end va_copy",
        "stdatomic.h": """ATOMIC_VAR_INIT ATOMIC_FLAG_INIT kill_dependency atomic_flag memory_order atomic_thread_fence
            atomic_signal_fence atomic_is_lock_free atomic_store atomic_load atomic_exchange""",
        "stdbool.h": "bool true false __bool_true_false_are_defined",
        "stddef.h": "ptrdiff_t size_t max_align_t wchar_t NULL offsetof",
        "stdint.h": """intmax_t uintmax_t intptr_t uintptr_t PTRDIFF_MIN PTRDIFF_MAX SIG_ATOMIC_MIN SIG_ATOMIC_MAX
            SIZE_MAX WCHAR_MIN WCHAR_MAX WINT_MIN WINT_MAX INTMAX_C UINTMAX_C""",
        "stdio.h": """FILE fpos_t _IOFBF _IOLBF _IONBF BUFSIZ EOF FOPEN_MAX FILENAME_MAX L_tmpnam SEEK_CUR SEEK_END
            SEEK_SET TMP_MAX stderr stdin stdout remove rename tmpfile tmpnam fclose fflush fopen freopen setbuf
            setvbuf fprintf fscanf printf scanf snprintf sprintf sscanf vfprintf vfscanf vprintf vscanf vsnprintf
            vsprintf vsscanf fgetc fgets fputc fputs getc getchar gets putc putchar puts ungetc fread fwrite
            fgetpos fseek fsetpos ftell rewind clearerr feof ferror perror NULL size_t""",
        "stdlib.h": """div_t ldiv_t lldiv_t EXIT_FAILURE EXIT_SUCCESS RAND_MAX MB_CUR_MAX atof atoi atol atoll strtod
            strtof strtold strtol strtoll strtoul strtoull rand srand calloc free malloc realloc aligned_alloc abort
            atexit at_quick_exit exit _Exit quick_exit getenv system bsearch qsort abs labs llabs div ldiv lldiv
            mblen mbtowc wctomb mbstowcs wcstombs NULL size_t wchar_t""",
        "stdnoreturn.h": "noreturn",
        "string.h": """memcpy memmove strcpy strncpy strcat strncat memcmp strcmp strcoll strncmp strxfrm memchr strchr
            strcspn strpbrk strrchr strspn strstr strtok memset strerror strlen NULL size_t""",
        "threads.h": """thread_local ONCE_FLAG_INIT TSS_DTOR_ITERATIONS cnd_t thrd_t tss_t mtx_t tss_dtor_t thrd_start_t
            once_flag call_once""",
        "time.h": """CLOCKS_PER_SEC TIME_UTC clock_t time_t timespec tm clock difftime mktime time timespec_get asctime
            ctime gmtime localtime strftime NULL size_t""",
        "uchar.h": "mbstate_t char16_t char32_t mbrtoc16 c16rtomb mbrtoc32 c32rtomb",
        "wchar.h": """wint_t WEOF fwprintf fwscanf swprintf swscanf vfwprintf vfwscanf vswprintf vswscanf vwprintf
            vwscanf wprintf wscanf fgetwc fgetws fputwc fputws fwide getwc getwchar putwc putwchar ungetwc btowc
            wctob mbsinit mbrlen mbrtowc wcrtomb mbsrtowcs wcsrtombs wmemcpy wmemmove wmemcmp wmemchr wmemset
            wchar_t mbstate_t tm NULL size_t WCHAR_MIN WCHAR_MAX""",
        "wctype.h": """wctrans_t wctype_t iswalnum iswalpha iswblank iswcntrl iswdigit iswgraph iswlower iswprint
            iswpunct iswspace iswupper iswxdigit iswctype wctype towlower towupper towctrans wctrans wint_t WEOF""",
        # not clause 7, but declared by the <math.h> of glibc, newlib and others (POSIX, BSD, SVID)
        "math.h (common extensions)": "j0 j1 jn y1 yn signgam gamma drem finite significand HUGE MAXFLOAT",
    }.items()
}

#: (pattern, who reserves it): 7.26 future library directions, the common M_ constants, a leading underscore.
RESERVED_PATTERNS: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(pattern + r"\Z"), rule)
    for pattern, rule in (
        (r"_.*", "C 7.1.3 (a leading underscore)"),
        (r"E[0-9A-Z][A-Za-z0-9_]*", "errno.h, C 7.26.3 (E followed by a digit or capital)"),
        (r"FE_[A-Z][A-Za-z0-9_]*", "fenv.h, C 7.26.4 (FE_ and a capital)"),
        (r"(PRI|SCN)[a-zX][A-Za-z0-9_]*", "inttypes.h, C 7.26.5 (PRI or SCN and a lower-case letter or X)"),
        (r"LC_[A-Z][A-Za-z0-9_]*", "locale.h, C 7.26.6 (LC_ and a capital)"),
        (r"(SIG|SIG_)[A-Z][A-Za-z0-9_]*", "signal.h, C 7.26.9 (SIG or SIG_ and a capital)"),
        (r"u?int[A-Za-z0-9_]*_t", "stdint.h, C 7.26.8 (int or uint ... _t)"),
        (r"U?INT[A-Za-z0-9_]*_(MAX|MIN|C)", "stdint.h, C 7.26.8 (INT or UINT ... _MAX, _MIN or _C)"),
        (r"(is|to)[a-z][A-Za-z0-9_]*", "ctype.h/wctype.h, C 7.26.2 (is or to and a lower-case letter)"),
        (r"(str|mem|wcs)[a-z][A-Za-z0-9_]*", "string.h/stdlib.h/wchar.h, C 7.26.10-12 (str, mem or wcs and a lower-case letter)"),
        (r"c(erf|erfc|exp2|expm1|log10|log1p|log2|lgamma|tgamma)[fl]?", "complex.h, C 7.26.1"),
        (r"(atomic|memory_order)_[a-z][A-Za-z0-9_]*", "stdatomic.h, C11 7.31.8"),
        (r"ATOMIC_[A-Z][A-Za-z0-9_]*", "stdatomic.h, C11 7.31.8"),
        (r"(cnd|mtx|thrd|tss)_[a-z][A-Za-z0-9_]*", "threads.h, C11 7.31.15"),
        (r"M_[A-Z0-9_]+l?", "math.h (common extension: M_PI and the other M_ constants)"),
    )
)


def reserved_by(name: str) -> str | None:
    """Which header or rule declares or reserves ``name`` as a C identifier, or None."""
    for header, names in HEADER_NAMES.items():
        if name in names:
            return header
    for pattern, rule in RESERVED_PATTERNS:
        if pattern.match(name):
            return rule
    return None
