#pragma once
// Planted bad include: the layering check must fail on this tree.
#include <sqlite3.h>
#include <thread>
#include "core/graph.h"
