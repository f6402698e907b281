/* remnant core: umbrella header. */
#ifndef REMNANT_CORE_ALL_H
#define REMNANT_CORE_ALL_H
#include "remnant/error.h"
#include "remnant/fixed.h"
#include "remnant/table.h"
#include "remnant/model.h"
#include "remnant/law.h"
#include "remnant/core.h"
#endif
