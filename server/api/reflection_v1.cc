#include "server/api/reflection_v1.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <grpcpp/grpcpp.h>

#include <set>

#include "grpc/reflection/v1/reflection.grpc.pb.h"

namespace svbrdf::server {
namespace {

namespace refl = ::grpc::reflection::v1;
using google::protobuf::DescriptorPool;
using google::protobuf::FileDescriptor;

class ReflectionV1Service final : public refl::ServerReflection::Service {
 public:
  explicit ReflectionV1Service(std::vector<std::string> service_names)
      : service_names_(std::move(service_names)) {}

  grpc::Status ServerReflectionInfo(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<refl::ServerReflectionResponse, refl::ServerReflectionRequest>*
          stream) override {
    refl::ServerReflectionRequest request;
    while (!context->IsCancelled() && stream->Read(&request)) {
      refl::ServerReflectionResponse response;
      response.set_valid_host(request.host());
      *response.mutable_original_request() = request;
      Answer(request, response);
      if (!stream->Write(response)) break;
    }
    return grpc::Status::OK;
  }

 private:
  void Answer(const refl::ServerReflectionRequest& request,
              refl::ServerReflectionResponse& response) const {
    const DescriptorPool* pool = DescriptorPool::generated_pool();
    using Case = refl::ServerReflectionRequest::MessageRequestCase;
    switch (request.message_request_case()) {
      case Case::kFileByFilename:
        return Files(pool->FindFileByName(request.file_by_filename()), request.file_by_filename(),
                     response);
      case Case::kFileContainingSymbol:
        return Files(pool->FindFileContainingSymbol(request.file_containing_symbol()),
                     request.file_containing_symbol(), response);
      case Case::kFileContainingExtension: {
        const auto& ext = request.file_containing_extension();
        const auto* type = pool->FindMessageTypeByName(ext.containing_type());
        const auto* field =
            type ? pool->FindExtensionByNumber(type, ext.extension_number()) : nullptr;
        return Files(field ? field->file() : nullptr, ext.containing_type(), response);
      }
      case Case::kAllExtensionNumbersOfType: {
        const auto* type = pool->FindMessageTypeByName(request.all_extension_numbers_of_type());
        if (type == nullptr) {
          return Error(grpc::StatusCode::NOT_FOUND,
                       "no message type " + request.all_extension_numbers_of_type(), response);
        }
        std::vector<const google::protobuf::FieldDescriptor*> extensions;
        pool->FindAllExtensions(type, &extensions);
        auto* out = response.mutable_all_extension_numbers_response();
        out->set_base_type_name(type->full_name());
        for (const auto* e : extensions) out->add_extension_number(e->number());
        return;
      }
      case Case::kListServices:
        for (const std::string& name : service_names_) {
          response.mutable_list_services_response()->add_service()->set_name(name);
        }
        return;
      default:
        return Error(grpc::StatusCode::INVALID_ARGUMENT,
                     "the request names no reflection query (file_by_filename, "
                     "file_containing_symbol, file_containing_extension, "
                     "all_extension_numbers_of_type or list_services)",
                     response);
    }
  }

  // The file and everything it imports, each serialized once.
  static void Files(const FileDescriptor* file, const std::string& asked,
                    refl::ServerReflectionResponse& response) {
    if (file == nullptr) {
      return Error(grpc::StatusCode::NOT_FOUND, "nothing known as '" + asked + "'", response);
    }
    std::set<std::string> seen;
    std::vector<const FileDescriptor*> pending = {file};
    auto* out = response.mutable_file_descriptor_response();
    while (!pending.empty()) {
      const FileDescriptor* next = pending.back();
      pending.pop_back();
      if (!seen.insert(next->name()).second) continue;
      google::protobuf::FileDescriptorProto proto;
      next->CopyTo(&proto);
      out->add_file_descriptor_proto(proto.SerializeAsString());
      for (int i = 0; i < next->dependency_count(); ++i) pending.push_back(next->dependency(i));
    }
  }

  static void Error(grpc::StatusCode code, const std::string& message,
                    refl::ServerReflectionResponse& response) {
    response.mutable_error_response()->set_error_code(static_cast<int>(code));
    response.mutable_error_response()->set_error_message(message);
  }

  std::vector<std::string> service_names_;
};

}  // namespace

std::unique_ptr<grpc::Service> MakeReflectionV1Service(std::vector<std::string> service_names) {
  return std::make_unique<ReflectionV1Service>(std::move(service_names));
}

}  // namespace svbrdf::server
