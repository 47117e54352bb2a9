# Makefile fragment: link an sdpgen-generated controller into firmware.
#
#   SDPGEN_DIR   := path/to/generated          # where NAME.h and NAME.c are
#   SDPGEN_MODEL := paper_example_float        # the model's name
#   include path/to/firmware.mk
#
# then add $(SDPGEN_OBJECTS) to your link and $(SDPGEN_CFLAGS) to your CFLAGS.
# The generated C is C99, needs only <math.h> (link libm: -lm), uses no heap and
# no globals, and compiles warning-free with -Wall -Wextra -Wpedantic -Wconversion.
# A real = "fixed" controller needs only <stdint.h> and no libm (main_fixed.c).

SDPGEN_DIR ?= generated
SDPGEN_MODEL ?= paper_example_float
SDPGEN_SOURCES := $(SDPGEN_DIR)/$(SDPGEN_MODEL).c
SDPGEN_OBJECTS := $(SDPGEN_SOURCES:.c=.o)
SDPGEN_CFLAGS := -std=c99 -I$(SDPGEN_DIR)
SDPGEN_LDLIBS := -lm

$(SDPGEN_OBJECTS): $(SDPGEN_SOURCES) $(SDPGEN_DIR)/$(SDPGEN_MODEL).h
	$(CC) $(CFLAGS) $(SDPGEN_CFLAGS) -c $< -o $@
