/* redyn_state.c: FMU states as bytes (FMI's serialize and deserialize): a tag, the FMU's
 * token zero-padded, then the rf_values of the instance; bytes with another tag or size
 * (another FMU's, or another build's) are refused.
 */
#include <string.h>

#include "redyn_core.h"

#define TAG_SIZE 64   /* RF_TOKEN, zero-padded */

size_t rf_serialized_size(void) {
  return TAG_SIZE + sizeof(rf_values);
}

void rf_serialize(const rf_values* state, unsigned char* bytes) {
  memset(bytes, 0, TAG_SIZE);
  strncpy((char*)bytes, RF_TOKEN, TAG_SIZE - 1);
  memcpy(bytes + TAG_SIZE, state, sizeof *state);
}

int rf_deserialize(rf_instance* inst, const unsigned char* bytes, size_t size, rf_values* state) {
  char tag[TAG_SIZE];
  memset(tag, 0, TAG_SIZE);
  strncpy(tag, RF_TOKEN, TAG_SIZE - 1);
  if (size != rf_serialized_size() || memcmp(bytes, tag, TAG_SIZE) != 0) {
    rf_message(inst, RF_ERROR, "the serialized FMU state (%u bytes) was not written by this "
               "FMU (%s, %u bytes)", (unsigned)size, RF_MODEL_NAME,
               (unsigned)rf_serialized_size());
    return RF_ERROR;
  }
  memcpy(state, bytes + TAG_SIZE, sizeof *state);
  return RF_OK;
}
